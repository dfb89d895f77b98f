"""Discharge one SMT-LIB2 script with z3 and, independently, with cvc5.

Both solvers read the same text; neither sees the other's terms. A timeout or an
incomplete answer is `unknown`, never a verdict."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction

RESULTS = ("sat", "unsat", "unknown")


@dataclass
class SolverResult:
    """One solver's answer to one script; `model` maps declared names to Python values."""
    solver: str
    version: str
    result: str
    seconds: float
    model: dict[str, object] | None = None
    reason: str = ""
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        out = {"result": self.result, "seconds": round(self.seconds, 4)}
        if self.reason:
            out["reason"] = self.reason
        return out


def _name(text: str) -> str:
    return text[1:-1] if text.startswith("|") and text.endswith("|") else text


def z3_version() -> str:
    import z3
    return z3.get_version_string()


def cvc5_version() -> str:
    import cvc5
    v = cvc5.Solver(cvc5.TermManager()).getVersion()
    return v.decode() if isinstance(v, bytes) else str(v)


def run_z3(text: str, timeout_ms: int = 10000) -> SolverResult:
    """Parse the script with z3 and check it; read the model on sat."""
    import z3
    t0 = time.perf_counter()
    s = z3.Solver()
    s.set("timeout", int(timeout_ms))
    try:
        s.from_string(text)
    except z3.Z3Exception as e:
        return SolverResult("z3", z3_version(), "unknown", time.perf_counter() - t0,
                            reason=f"z3 could not parse the script: {e}")
    r = s.check()
    dt = time.perf_counter() - t0
    if r == z3.unsat:
        return SolverResult("z3", z3_version(), "unsat", dt)
    if r == z3.unknown:
        return SolverResult("z3", z3_version(), "unknown", dt, reason=s.reason_unknown())
    m = s.model()
    model = {}
    for d in m.decls():
        if d.arity() == 0:
            model[d.name()] = _z3_value(m[d])
    return SolverResult("z3", z3_version(), "sat", dt, model)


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


def run_cvc5(text: str, timeout_ms: int = 10000) -> SolverResult:
    """Parse the script with cvc5's own SMT-LIB parser and run its commands."""
    import cvc5
    t0 = time.perf_counter()
    tm = cvc5.TermManager()
    s = cvc5.Solver(tm)
    version = cvc5_version()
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
            out = cmd.invoke(s, sm)
            if out.strip() in RESULTS:
                answer = out.strip()
    except RuntimeError as e:
        return SolverResult("cvc5", version, "unknown", time.perf_counter() - t0,
                            reason=f"cvc5 could not run the script: {e}")
    dt = time.perf_counter() - t0
    if answer != "sat":
        return SolverResult("cvc5", version, answer or "unknown", dt,
                            reason="" if answer == "unsat" else "resource or time limit, or incomplete")
    model = {}
    for t in sm.getDeclaredTerms():
        if t.getSort().isFunction():
            continue
        model[_name(str(t))] = _cvc5_value(s.getValue(t))
    return SolverResult("cvc5", version, "sat", dt, model)


def _cvc5_value(v):
    if v.isBooleanValue():
        return v.getBooleanValue()
    if v.isIntegerValue() and v.getSort().isInteger():
        return int(v.getIntegerValue())
    if v.isRealValue():
        return Fraction(v.getRealValue())
    return _name(str(v))


def run_both(text: str, timeout_ms: int = 10000) -> tuple[SolverResult, SolverResult]:
    return run_z3(text, timeout_ms), run_cvc5(text, timeout_ms)
