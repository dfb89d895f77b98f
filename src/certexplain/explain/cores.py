"""Blocking cores: every subset-minimal set of a behaviour's requirements that no change of
the actionable variables can satisfy (non-actionable readings pinned, ranges respected).

MUS enumeration (MARCO) over one assumption literal per requirement, on one solver
session with the pinned readings asserted (solve.Session.marco)."""
from __future__ import annotations

from dataclasses import dataclass

from ..solve import Deadline, Session
from ..state import reading_problem


@dataclass
class Cores:
    """The result of a core enumeration. `complete` is False on timeout (then `cores` may
    miss some); `fail_safe` are constraints blocked because they read a bad reading."""
    cores: list[tuple[str, ...]]
    complete: bool
    fail_safe: tuple[str, ...] = ()


def requirements(spec, behaviour: str) -> tuple[str, ...]:
    """b.requires in spec order."""
    req = set(spec.behaviours[behaviour].requires)
    return tuple(c for c in spec.constraints if c in req)


def reads(spec, constraints) -> list[str]:
    """Variables the constraints read, in spec order."""
    used = set()
    for c in constraints:
        used |= spec.constraints[c].variables
    return [v for v in spec.variables if v in used]


def bad_readings(spec, state: dict, names) -> dict[str, str]:
    """{variable: problem} for the unusable readings among names."""
    out = {}
    for n in names:
        p = reading_problem(spec.variables[n], state.get(n))
        if p:
            out[n] = p
    return out


def pinned_scope(spec, state: dict, constraints) -> tuple[list[str], dict[str, str]]:
    """Non-actionable variables the constraints read (to pin) and their bad readings."""
    names = [v for v in reads(spec, constraints) if not spec.variables[v].actionable]
    bad = bad_readings(spec, state, names)
    return [v for v in names if v not in bad], bad


def blocking_cores(env, state: dict, behaviour: str, *, timeout: float | None = 5.0,
                   deadline: Deadline | None = None) -> Cores:
    """All blocking cores of `behaviour` in `state` (each tuple in spec order)."""
    spec = env.spec
    reqs = requirements(spec, behaviour)
    pins, bad = pinned_scope(spec, state, reqs)
    fail_safe = tuple(c for c in reqs if spec.constraints[c].variables & bad.keys())
    rest = [c for c in reqs if c not in fail_safe]
    deadline = deadline or Deadline(timeout)
    cores, complete = _marco(env, state, pins, rest, deadline, "exact")
    from .counterfactual import on_float_model
    if cores and on_float_model(env):   # exact reals are a candidate verdict: float64 decides
        cores, complete = _on_controller(env, state, pins, rest, behaviour, deadline, cores,
                                         complete)
    order = {c: i for i, c in enumerate(reqs)}
    out = [(c,) for c in fail_safe] + cores
    out = sorted({tuple(sorted(x, key=order.__getitem__)) for x in out},
                 key=lambda x: (len(x), [order[c] for c in x]))
    return Cores(out, complete, fail_safe)


def _marco(env, state: dict, pins, names, deadline: Deadline, mode: str):
    """The minimal unsatisfiable sets of the named requirements in `mode` (exact reals, or
    the float model of the runtime, whose unsat cores no float64 state escapes)."""
    s = Session(env.encoding(mode), deadline)
    s.add(*s.enc.pin(state, pins))
    lits = {c: s.holds(c) for c in names}
    found, complete = s.marco(list(lits.values()))
    name = {lit.get_id(): c for c, lit in lits.items()}
    return [tuple(name[x.get_id()] for x in core) for core in found], complete


def _on_controller(env, state, pins, names, behaviour, deadline: Deadline, cores, complete):
    """The exact cores that also block in the float model of the runtime; where one does
    not, the cores of the float model (no float64 state escapes them), and none only when
    a state the controller permits was found. A spec the float model cannot express keeps
    the exact verdict."""
    from ..ir.walk import UnsupportedOperatorError
    from .controller import relaxed
    values = {v: state[v] for v in pins}
    conds = {c: relaxed(env, c, values) for c in names}
    if all(conds[c] is not None for core in cores for c in core):
        s = Session(env.encoding("exact"), deadline)       # margins relaxed by their rounding
        if all(s.check(facts=[s.prepared(conds[c]) for c in core], model=False) == "unsat"
               for core in cores):
            return cores, complete
    try:
        s = Session(env.encoding("float"), deadline)
        s.add(*s.enc.pin(state, pins))
        lits = {c: s.holds(c) for c in names}
        verdicts = [s.check(*[lits[c] for c in core], model=False) for core in cores]
        if all(v == "unsat" for v in verdicts):
            return cores, complete
        found, done = _marco(env, state, pins, names, deadline, "float")
    except UnsupportedOperatorError:
        return cores, complete
    if not found and not _reachable(env, state, behaviour, deadline):
        return cores, complete             # the float model over-approximates: exact decides
    return found, done


def _reachable(env, state: dict, behaviour: str, deadline: Deadline) -> bool:
    """A state the controller permits `behaviour` in was found (float model + runtime)."""
    from .controller import float_solve
    from .problem import Problem
    if bad_readings(env.spec, state, reads(env.spec, requirements(env.spec, behaviour))):
        return False
    prob = Problem(env, state, behaviour, "l1")
    if not prob.free:
        return False
    return float_solve(prob, (), deadline.part(0.5))[1] is not None
