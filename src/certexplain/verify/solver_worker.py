"""One SMT solver (z3 or cvc5) in a process of its own, run by `solvers.py`.

    python -P solver_worker.py z3|cvc5 MEMORY_MB

Reads one JSON request per line (`{"text": SMT-LIB2 script, "timeout_ms": n}`) and writes
one JSON answer per line (`{"result", "seconds", "model", "reason"}`; model values tagged
`b` bool, `i` int, `q` "num/den" rational, `s` name). It imports no part of certexplain, so
it starts fast, and its address space is capped at MEMORY_MB, so a solver that runs away
with memory dies here, not in the caller. The caller kills it at the deadline."""
from __future__ import annotations

import json
import resource
import sys
import time
from fractions import Fraction

RESULTS = ("sat", "unsat", "unknown")


def _name(text: str) -> str:
    return text[1:-1] if text.startswith("|") and text.endswith("|") else text


def _tag(v):
    if isinstance(v, bool):
        return {"b": v}
    if isinstance(v, int):
        return {"i": str(v)}
    if isinstance(v, Fraction):
        return {"q": f"{v.numerator}/{v.denominator}"}
    return {"s": str(v)}


def version(solver: str) -> str:
    if solver == "z3":
        import z3
        return z3.get_version_string()
    import cvc5
    v = cvc5.Solver(cvc5.TermManager()).getVersion()
    return v.decode() if isinstance(v, bytes) else str(v)


def solve_z3(text: str, timeout_ms: int, memory_mb: int) -> dict:
    import z3
    t0 = time.perf_counter()
    z3.set_param("memory_max_size", int(memory_mb))
    s = z3.Solver()
    s.set("timeout", int(timeout_ms))
    try:
        s.from_string(text)
    except z3.Z3Exception as e:
        return {"result": "unknown", "reason": f"z3 could not parse the script: {e}",
                "seconds": time.perf_counter() - t0}
    r = s.check()
    out = {"seconds": time.perf_counter() - t0}
    if r == z3.unsat:
        return {**out, "result": "unsat"}
    if r == z3.unknown:
        return {**out, "result": "unknown", "reason": s.reason_unknown()}
    m = s.model()
    model = {d.name(): _tag(_z3_value(m[d])) for d in m.decls() if d.arity() == 0}
    return {**out, "result": "sat", "model": model}


def _z3_value(v):
    import z3
    if z3.is_true(v):
        return True
    if z3.is_false(v):
        return False
    if z3.is_int_value(v):
        return v.as_long()
    if z3.is_rational_value(v):
        return Fraction(v.numerator_as_long(), v.denominator_as_long())
    if z3.is_algebraic_value(v):
        return Fraction(v.approx(20).as_fraction())
    return _name(str(v))


def solve_cvc5(text: str, timeout_ms: int, memory_mb: int) -> dict:
    import cvc5
    t0 = time.perf_counter()
    tm = cvc5.TermManager()
    s = cvc5.Solver(tm)
    s.setOption("produce-models", "true")
    s.setOption("tlimit-per", str(int(timeout_ms)))
    s.setOption("nl-cov", "true")          # complete for nonlinear real arithmetic (sqrt axioms)
    sm = cvc5.SymbolManager(tm)
    parser = cvc5.InputParser(s, sm)
    answer = ""
    try:
        parser.setStringInput(cvc5.InputLanguage.SMT_LIB_2_6, text, "obligation")
        while True:
            cmd = parser.nextCommand()
            if cmd.isNull():
                break
            said = cmd.invoke(s, sm).strip()
            if said in RESULTS:
                answer = said
    except RuntimeError as e:
        return {"result": "unknown", "reason": f"cvc5 could not run the script: {e}",
                "seconds": time.perf_counter() - t0}
    out = {"seconds": time.perf_counter() - t0}
    if answer != "sat":
        return {**out, "result": answer or "unknown",
                **({} if answer == "unsat" else {"reason": "resource or time limit, or incomplete"})}
    model = {}
    for t in sm.getDeclaredTerms():
        if not t.getSort().isFunction():
            model[_name(str(t))] = _tag(_cvc5_value(s.getValue(t)))
    return {**out, "result": "sat", "model": model}


def _cvc5_value(v):
    if v.isBooleanValue():
        return v.getBooleanValue()
    if v.isIntegerValue() and v.getSort().isInteger():
        return int(v.getIntegerValue())
    if v.isRealValue():
        return Fraction(v.getRealValue())
    return _name(str(v))


SOLVE = {"z3": solve_z3, "cvc5": solve_cvc5}


def serve(solver: str, memory_mb: int) -> None:
    solve = SOLVE[solver]
    ready = {"ready": version(solver)}
    limit = int(memory_mb) * 1024 * 1024
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:              # never above a limit set for us already
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    out = sys.stdout
    out.write(json.dumps(ready) + "\n")
    out.flush()
    for line in sys.stdin:
        request = json.loads(line)
        try:
            answer = solve(request["text"], request["timeout_ms"], memory_mb)
        except MemoryError:                 # the solver's state is lost: answer, then end
            out.write(json.dumps({"result": "unknown", "seconds": 0.0, "reason":
                                  f"out of memory (budget {memory_mb} MiB)"}) + "\n")
            out.flush()
            return
        out.write(json.dumps(answer) + "\n")
        out.flush()


if __name__ == "__main__":
    serve(sys.argv[1], int(sys.argv[2]))
