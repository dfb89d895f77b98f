"""`prove`: obligations over the SMT encoding of the whole decision function.

Each obligation is one SMT-LIB2 script asserting the negation of a claim; `unsat` means the
claim holds in every state of the domain, for every candidate. The same text is discharged
by z3 and by cvc5; `proved` needs both to say unsat, `refuted` needs a counterexample that
the runtime evaluator confirms, and anything else (a timeout, a solver disagreement) is
`unknown`. Disagreement is an error."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..backends.runtime import EVAL_ERRORS, compile_expr
from ..backends.smtlib import Script, sym
from ..ir import cmp, conj, iter_nodes
from ..ir.nodes import neg_bool
from ..ir.passes import Lowering
from ..ir.passes.decision import behaviour_type
from ..solve import Deadline, Session
from .check import claim_fails, condition_nodes, negated
from .robust_prove import confirm as robust_confirm, is_robust, obligations as robust_obligations, \
    search as robust_search
from .solvers import SolverResult, cvc5_version, run as run_solvers, z3_version

PROVED, REFUTED, UNKNOWN = "proved", "refuted", "unknown"
TERMINAL = "builtin.terminal-always-permitted"
CHAINS = "builtin.chains-end-at-terminal"


@dataclass
class Obligation:
    """One claim about the envelope and the SMT-LIB2 script that refutes its negation."""
    id: str
    kind: str                  # builtin / property / assumption
    claim: str
    smt2: str
    depth: int | None = None   # a claim over runs: the k of its k-induction (temporal/prove.py)
    temporal: object = None    # ... and what its counterexamples are checked with


@dataclass
class Outcome:
    """The result of discharging one obligation with both solvers."""
    obligation: Obligation
    status: str
    results: dict[str, SolverResult]
    counterexample: dict | None = None
    confirmed: bool | None = None
    error: str = ""
    certificate: str | None = None
    note: str = ""

    def to_json(self) -> dict:
        return {"id": self.obligation.id, "kind": self.obligation.kind,
                "claim": self.obligation.claim, "status": self.status,
                "solver": {k: r.result for k, r in self.results.items()},
                "seconds": {k: round(r.seconds, 4) for k, r in self.results.items()},
                **({"reasons": {k: r.reason for k, r in self.results.items() if r.reason}}
                   if any(r.reason for r in self.results.values()) else {}),
                "certificate": self.certificate, "counterexample": self.counterexample,
                **({"confirmed": self.confirmed} if self.counterexample is not None else {}),
                **({"error": self.error} if self.error else {}),
                **({"note": self.note} if self.note else {})}


@dataclass
class ProveReport:
    envelope: str
    version: str
    digest: str
    outcomes: list[Outcome]
    solvers: dict[str, str] = field(default_factory=dict)
    directory: str | None = None

    @property
    def ok(self) -> bool:
        """Every obligation proved and no solver disagreement."""
        return all(o.status == PROVED and not o.error for o in self.outcomes)

    def to_json(self) -> dict:
        return {"envelope": self.envelope, "version": self.version, "digest": self.digest,
                "proved": self.ok, "solvers": self.solvers, "certificates": self.directory,
                "obligations": [o.to_json() for o in self.outcomes]}

    def text(self) -> str:
        n = sum(o.status == PROVED for o in self.outcomes)
        lines = [f"{self.envelope} {self.version}: {n}/{len(self.outcomes)} obligations proved "
                 f"(z3 {self.solvers.get('z3', '?')}, cvc5 {self.solvers.get('cvc5', '?')})"]
        for o in self.outcomes:
            res = ", ".join(f"{k} {r.result}" for k, r in o.results.items())
            lines.append(f"  {o.status:8} {o.obligation.id}   [{res}]")
            if o.obligation.kind != "builtin":
                lines.append(f"           {o.obligation.claim}")
            if o.error:
                lines.append(f"           ERROR: {o.error}")
            if o.status == UNKNOWN:
                lines += [f"           {k}: {r.reason}" for k, r in o.results.items() if r.reason]
            if o.note:
                lines.append(f"           note: {o.note}")
            if o.counterexample is not None:
                ce = o.counterexample
                if "state" in ce:
                    lines.append("           counterexample: " + ", ".join(
                        f"{k}={v!r}" for k, v in ce["state"].items()))
                rest = {k: v for k, v in ce.items() if k != "state"}
                if rest:
                    lines.append("           " + ", ".join(f"{k}={v}" for k, v in rest.items()))
        if self.directory:
            lines.append(f"certificates: {self.directory}")
        return "\n".join(lines)


# obligations ------------------------------------------------------------------
def _script(spec, comment: str) -> tuple[Script, Lowering]:
    """A fresh float-model lowering per obligation: its auxiliaries are numbered from 1, so
    the text depends on the obligation alone (certificates can be re-derived)."""
    return Script(spec, comment=comment), Lowering(spec, "float")


def obligations(env, depths: dict | None = None) -> list[Obligation]:
    """The built-in obligations, then one per declared assumption and per property; each is
    the negation of a claim, over the float model of the runtime (ir/passes/float_model).
    An envelope with time proves its claims over runs (temporal/prove.py; `depths` gives
    the k of each k-induction, as a certificate records it)."""
    if _over_runs(env):
        from ..temporal.prove import obligations as over_runs
        return over_runs(env, depths or {})
    from ..members import for_solvers
    env = for_solvers(env)                 # collections: every member count 0..max
    spec = env.spec
    out = []
    t = spec.terminal
    sc, low = _script(spec, f"{spec.id}: {TERMINAL}\nsat = a state where {t} is blocked")
    sc.add(low.lower(conj([low.domain(), neg_bool(low.permitted(t))])))
    out.append(Obligation(TERMINAL, "builtin", f"{t} is permitted in every state of the domain",
                          sc.text()))
    out.append(Obligation(CHAINS, "builtin", f"every fallback chain ends at {t}",
                          _chains_script(spec)))
    for a in spec.assumptions:
        sc, low = _script(spec, f"{spec.id}: assumption {a.id}: {a.text}")
        sc.add(low.lower(neg_bool(low.condition(a.holds))))
        out.append(Obligation(f"assumption.{a.id}", "assumption", a.text, sc.text()))
    for p in spec.properties:
        sc, low = _script(spec, f"{spec.id}: property {p.id}: {p.text}\n"
                                "decision = the controller's decision for candidate")
        body = conj([low.domain(), cmp("eq", low.decided, low.decision()),
                     neg_bool(low.condition(p.claim, lazy=True))])
        sc.add(low.lower(body))
        out.append(Obligation(p.id, "property", p.text, sc.text()))
    out += robust_obligations(env, Obligation)
    return out


def _over_runs(env) -> bool:
    from ..temporal.model import has_temporal_claims
    return getattr(env, "temporal", None) is not None or has_temporal_claims(env.spec)


def _chains_script(spec) -> str:
    """`fallback` as a function on behaviours (a dangling fallback is stuck in place); every
    candidate reaches the terminal within |behaviours| steps iff the negation is unsat."""
    sc = Script(spec, comment=f"{spec.id}: {CHAINS}\nsat = a candidate whose chain never "
                              f"reaches {spec.terminal}")
    bt = behaviour_type(spec)
    sort = sc.sort_of(bt)
    t = spec.terminal
    body = sc.ctor(bt, t)
    for b, beh in reversed(list(spec.behaviours.items())):
        nxt = beh.fallback if beh.fallback in spec.behaviours else b
        if b == t:
            continue
        body = f"(ite (= b {sc.ctor(bt, b)}) {sc.ctor(bt, nxt)} {body})"
    reach = sym("candidate")
    for _ in range(len(spec.behaviours)):
        reach = f"({sym('fallback')} {reach})"
    sc.declare("candidate", bt)
    sc.define(f"(define-fun {sym('fallback')} ((b {sort})) {sort} {body})")
    sc.define(f"(assert (not (= {reach} {sc.ctor(bt, t)})))")
    return sc.text()


# discharging -------------------------------------------------------------------
def _state(env, model: dict) -> dict:
    """A complete state from a solver's model (undeclared variables take their low end)."""
    sc = Script(env.spec)
    out = {}
    for name, var in env.spec.variables.items():
        k = var.type.kind
        v = sc.decode(model, var.type, name)
        if k == "real":
            out[name] = float(v) if v is not None else float(var.range[0])
        elif k == "int":
            out[name] = int(v) if v is not None else int(var.range[0])
        elif k == "bool":
            out[name] = bool(v) if v is not None else False
        else:
            out[name] = v if v is not None else var.type.values[0]
    return out


def _behaviour(env, model: dict, name: str) -> str | None:
    sc = Script(env.spec)
    bt = behaviour_type(env.spec)
    return sc.decode(model, bt, name) if name in model else None


class _Confirm:
    """Turns a solver model into a counterexample the runtime evaluator confirms, or None."""

    def __init__(self, env, ob: Obligation):
        self.env, self.ob = env, ob

    def __call__(self, model: dict) -> dict | None:
        env, spec, ob = self.env, self.env.spec, self.ob
        if is_robust(ob):
            return robust_confirm(env, ob, model, lambda m: _state(env, m))
        if ob.id == CHAINS:
            c = _behaviour(env, model, "candidate")
            chain = spec.chain(c) if c else []
            if c and chain[-1] != spec.terminal:
                return {"candidate": c, "chain": chain}
            return None
        if ob.id == TERMINAL:
            s = _state(env, model)
            return {"state": s} if not env.permitted(spec.terminal, s) else None
        if ob.kind == "assumption":
            a = next(a for a in spec.assumptions if f"assumption.{a.id}" == ob.id)
            try:
                holds = bool(compile_expr(a.holds, spec)({}))
            except EVAL_ERRORS:
                holds = False
            return {"parameters": {f"P.{n}": p.value for n, p in spec.parameters.items()
                                   if n in {x.value for x in _params(a.holds)}}} if not holds else None
        p = next(p for p in spec.properties if p.id == ob.id)
        s, c = _state(env, model), _behaviour(env, model, "candidate") or spec.nominal
        if claim_fails(env, compile_expr(p.claim, spec, lazy=True), s, c):
            return {"state": s, "candidate": c, "decision": env.decide(s, request=c).behaviour}
        return None


def _params(node):
    return [n for n in iter_nodes(node) if n.op == "param"]


def _search(env, ob: Obligation, timeout_ms: int) -> dict | None:
    """A float-robust counterexample found in exact arithmetic and confirmed by the runtime
    (margins kept away from their boundaries so that rounding cannot flip them)."""
    spec = env.spec
    s = Session(env.encoding("exact"), Deadline(timeout_ms / 1000))
    if ob.id == TERMINAL:
        t = spec.terminal
        conf = lambda st, m: not env.permitted(t, st)
        w, _ = s.witness((s.blocked(t),), conf, conditions=condition_nodes(spec, spec.behaviours[t].requires))
        return {"state": w} if w else None
    if is_robust(ob):
        return robust_search(env, ob, timeout_ms)
    if ob.kind != "property":
        return None
    p = next(p for p in spec.properties if p.id == ob.id)
    fn = compile_expr(p.claim, spec, lazy=True)
    conf = lambda st, m: claim_fails(env, fn, st, s.behaviour_of(s.enc.candidate, m))
    w, model = s.witness((), conf, facts=negated(s, p),
                         conditions=[(p.claim, False)] + condition_nodes(spec, list(spec.constraints)))
    if w is None:
        return None
    c = s.behaviour_of(s.enc.candidate, model)
    return {"state": w, "candidate": c, "decision": env.decide(w, request=c).behaviour}


def discharge(env, ob: Obligation, timeout_ms: int = 10000) -> Outcome:
    """Run the obligation's text through z3 and cvc5 and combine the answers."""
    from ..members import for_solvers
    env = for_solvers(env)
    results = run_solvers(("z3", "cvc5"), ob.smt2, timeout_ms)       # side by side
    return combine(env, ob, results, timeout_ms)


def combine(env, ob: Obligation, results: dict[str, SolverResult], timeout_ms: int) -> Outcome:
    from ..members import for_solvers
    env = for_solvers(env)
    out = _combine(env, ob, results, timeout_ms)
    if env.spec.layout is not None and out.counterexample and "state" in out.counterexample:
        from ..members import listed              # a counterexample lists its members
        out.counterexample["state"] = listed(env.spec, out.counterexample["state"])
    return out


def _combine(env, ob: Obligation, results: dict[str, SolverResult], timeout_ms: int) -> Outcome:
    answers = {k: r.result for k, r in results.items()}
    vals = set(answers.values())
    if vals == {"unsat"}:
        return Outcome(ob, PROVED, results)
    error = ""
    if {"sat", "unsat"} <= vals:
        error = "solvers disagree: " + ", ".join(f"{k} says {v}" for k, v in answers.items())
    if "sat" not in vals:
        if ob.temporal is not None:                  # a claim over runs: no exact search
            return Outcome(ob, UNKNOWN, results)
        # no model from either solver (a timeout in the float model, whose rounding
        # auxiliaries make satisfiable questions hard): look for a counterexample in exact
        # arithmetic, kept away from every boundary, and let the runtime confirm it
        ce = _search(env, ob, timeout_ms)
        if ce is None:
            return Outcome(ob, UNKNOWN, results)
        if "unsat" in vals:
            return Outcome(ob, UNKNOWN, results, ce, True, "a solver says unsat, but the "
                           "runtime evaluator confirms this counterexample")
        return Outcome(ob, REFUTED, results, ce, True, note="counterexample found in exact "
                       "arithmetic and confirmed by the runtime evaluator (the solvers gave no "
                       "verdict in the float model)")
    confirm = ob.temporal.confirm if ob.temporal is not None else _Confirm(env, ob)
    ce = None
    for r in results.values():
        if r.result == "sat" and r.model is not None:
            ce = confirm(r.model)
            if ce is not None:
                break
    if ce is None and ob.temporal is None:
        ce = _search(env, ob, timeout_ms)
    if error:
        return Outcome(ob, UNKNOWN, results, ce, True if ce else None, error)
    if ce is not None:
        return Outcome(ob, REFUTED, results, ce, True)
    if vals == {"sat"}:                  # refuted needs a runtime-confirmed counterexample
        return Outcome(ob, UNKNOWN, results, None, None, note="both solvers refute the claim in "
                       "exact arithmetic, but no counterexample survived float rounding")
    return Outcome(ob, UNKNOWN, results)


def prove(env, *, timeout_ms: int = 10000, progress=None) -> ProveReport:
    """Discharge every obligation of the envelope (no files are written; see certificate).
    `progress(obligation_id, done, total)`, if given, is called as each one starts."""
    if _over_runs(env):
        from ..temporal.prove import prove as over_runs
        return over_runs(env, timeout_ms=timeout_ms, progress=progress)
    obs = obligations(env)
    outs = []
    for i, ob in enumerate(obs):
        if progress is not None:
            progress(ob.id, i, len(obs))
        outs.append(discharge(env, ob, timeout_ms))
    return ProveReport(env.id, env.version, env.digest, outs,
                       {"z3": z3_version(), "cvc5": cvc5_version()})

