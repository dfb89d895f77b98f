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
    s = Session(env.encoding("exact"), deadline or Deadline(timeout))
    s.add(*s.enc.pin(state, pins))
    lits = {c: s.holds(c) for c in rest}
    found, complete = s.marco(list(lits.values()))
    name = {lit.get_id(): c for c, lit in lits.items()}
    cores = [tuple(name[x.get_id()] for x in core) for core in found]
    order = {c: i for i, c in enumerate(reqs)}
    out = [(c,) for c in fail_safe] + cores
    out = sorted({tuple(sorted(x, key=order.__getitem__)) for x in out},
                 key=lambda x: (len(x), [order[c] for c in x]))
    return Cores(out, complete, fail_safe)
