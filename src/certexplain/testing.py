"""Hypothesis strategies for users' test suites: probe an envelope's states and decisions.

    from hypothesis import given
    from certexplain.testing import boundary_states

    @given(boundary_states(env, "proximity", width=0.01))
    def test_close_workers_stop_the_robot(state):
        ...

`states` draws in-domain states, `boundary_states` draws states within `width` of a
constraint's boundary on both sides (found with the solver, confirmed by the runtime
evaluator), `decisions` draws the controller's decisions. With collections, a state lists
0..max members of each (with or without ids), and boundary states come from the solver's
member slots (every member count). Options are keyword-only;
argument errors are raised when the strategy is built, as hypothesis does."""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import z3
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

from .envelope import Envelope
from .state import reading_problem

__all__ = ["states", "boundary_states", "decisions"]


# argument checking ----------------------------------------------------------------
def _envelope(envelope) -> Envelope:
    if not isinstance(envelope, Envelope):
        raise InvalidArgument(f"Expected an Envelope (from certexplain.load) but got "
                              f"envelope={envelope!r}")
    return envelope


def _fixed(env: Envelope, fixed) -> dict:
    if fixed is None:
        return {}
    if not isinstance(fixed, Mapping):
        raise InvalidArgument(f"Expected a mapping of variable names to values but got "
                              f"fixed={fixed!r}")
    for name, value in fixed.items():
        if name in env.spec.collections:
            continue                              # a member list, judged by the controller
        if name not in env.spec.variables:
            raise InvalidArgument(f"Expected fixed to name variables of {env.id} (one of: "
                                  f"{', '.join(env.spec.variables)}) but got fixed={dict(fixed)!r}")
        problem = reading_problem(env.spec.variables[name], value)
        if problem:
            raise InvalidArgument(f"Expected a valid value for {name} ({problem}) but got "
                                  f"fixed[{name!r}]={value!r}")
    return dict(fixed)


def _width(width) -> float:
    if isinstance(width, bool) or not isinstance(width, (int, float)) \
            or not math.isfinite(width) or width <= 0:
        raise InvalidArgument(f"Expected width to be a positive finite number but got "
                              f"width={width!r}")
    return float(width)


def _variable_strategy(var):
    k = var.type.kind
    if k == "real":
        lo, hi = var.range
        return st.floats(min_value=float(lo), max_value=float(hi), allow_nan=False,
                         allow_infinity=False)
    if k == "int":
        return st.integers(min_value=int(var.range[0]), max_value=int(var.range[1]))
    if k == "bool":
        return st.booleans()
    return st.sampled_from(var.type.values)


# states ------------------------------------------------------------------------------
def states(envelope: Envelope, *, fixed: Mapping[str, object] | None = None) -> st.SearchStrategy[dict]:
    """Complete in-domain states (every variable inside its range or values), with the
    variables in `fixed` held at the given values."""
    env = _envelope(envelope)
    pins = _fixed(env, fixed)
    parts = {name: st.just(pins[name]) if name in pins else _variable_strategy(var)
             for name, var in env.spec.variables.items()}
    for cname, coll in env.spec.collections.items():
        parts[cname] = st.just(pins[cname]) if cname in pins else _members_strategy(coll)
    return st.fixed_dictionaries(parts)


def _members_strategy(coll) -> st.SearchStrategy[list]:
    """0..max members, each field in its domain; ids on every member, or on none."""
    member = st.fixed_dictionaries({f: _variable_strategy(v) for f, v in coll.fields.items()})
    lists = st.lists(member, min_size=0, max_size=coll.max)
    named = lists.map(lambda ws: [{"id": f"m{i + 1}", **m} for i, m in enumerate(ws)])
    return st.one_of(lists, named)


_states = states


# boundary states ----------------------------------------------------------------------
class _Boundary:
    """The solver side of boundary_states: one incremental z3 solver per strategy."""

    def __init__(self, env: Envelope, pins: dict, width: float, timeout_ms: int = 2000):
        from .members import for_solvers
        from .solve import Session
        self.top = env
        env = for_solvers(env)                   # collections: member slots, every count
        self.env, self.width = env, width
        self.pins = self.slot_pins(pins)         # in the solver's variables
        self.timeout_ms = timeout_ms
        enc = env.encoding("exact")
        low = enc.lowering
        self.s = s = Session(enc)
        self.m, self.d = {}, {}
        for cid, c in env.spec.constraints.items():
            m = low.margin(c.holds)
            self.m[cid] = s.prepared(m)
            self.d[cid] = s.prepared(low.defined(m))
        s.add(*enc.pin(self.pins, list(self.pins)))
        self.pool: dict[tuple[str, bool], dict | None] = {}

    def slot_pins(self, pins: dict) -> dict:
        """`fixed` in the solver's variables: a pinned member list is its count and its
        members' fields by slot (the other collections stay free)."""
        if self.env is self.top:
            return dict(pins)
        from .members import positional
        spec = self.top.spec
        out = {k: v for k, v in pins.items() if k in spec.variables}
        lists = {c: v for c, v in pins.items() if c in spec.collections}
        if lists:
            slots = positional(self.top, lists)
            for c, ms in lists.items():
                n = slots[f"{c}.count"]
                out[f"{c}.count"] = n
                out.update({k: v for k, v in slots.items() for i in range(len(ms) if isinstance(n, int) else 0)
                            if k.startswith(f"{c}[{i}].")})
        return out

    def band(self, cid: str, holds: bool, shrink: float = 1.0):
        w, m = self.width, self.m[cid]
        lo, hi = (0.0, w) if holds else (-w, 0.0)
        if shrink < 1.0:
            pad = (hi - lo) * (1 - shrink) / 2
            lo, hi = lo + pad, hi - pad
        out = [self.d[cid], m <= z3.RealVal(repr(hi)) if holds else m < z3.RealVal(repr(hi)),
               m >= z3.RealVal(repr(lo))]
        return out

    def ok(self, state: dict, cid: str, holds: bool) -> bool:
        from .views import PointView
        m = PointView(self.top).margins(self.listed(state))[cid]   # the solver's margin: at the point
        return (0 <= m <= self.width) if holds else (-self.width <= m < 0)

    def solve(self, cid: str, holds: bool, pin: dict) -> dict | None:
        from .solve import Deadline
        s = self.s
        for shrink in (1.0, 0.5):
            s.deadline = Deadline(self.timeout_ms / 1000)
            facts = s.enc.pin(pin, list(pin)) + self.band(cid, holds, shrink)
            if s.check(facts=facts) != "sat":
                return None
            state = s.state()
            state.update(self.pins)
            if self.ok(state, cid, holds):
                return self.listed(state)
        return None

    def listed(self, state: dict) -> dict:
        if self.env is self.top:
            return state
        from .members import listed
        return listed(self.env.spec, state)

    def seed(self, cid: str, holds: bool) -> dict | None:
        key = (cid, holds)
        if key not in self.pool:
            self.pool[key] = self.solve(cid, holds, {})
        return self.pool[key]


def boundary_states(envelope: Envelope, constraint: str | None = None, *,
                    width: float = 1e-3,
                    fixed: Mapping[str, object] | None = None) -> st.SearchStrategy[dict]:
    """Complete in-domain states whose margin for `constraint` (default: any constraint
    with a reachable boundary) lies within `width` of zero, drawn on both sides: holding
    (0 <= margin <= width) and violated (-width <= margin < 0). Each state is found by the
    solver near a drawn in-domain state and re-checked with the runtime evaluator."""
    env = _envelope(envelope)
    pins = _fixed(env, fixed)
    w = _width(width)
    if constraint is not None and constraint not in env.spec.constraints:
        raise InvalidArgument(f"Expected constraint to be one of {', '.join(env.spec.constraints)} "
                              f"or None but got constraint={constraint!r}")
    cids = [constraint] if constraint is not None else list(env.spec.constraints)
    return st.deferred(lambda: _boundary_strategy(env, pins, w, cids, constraint))


def _boundary_strategy(env: Envelope, pins: dict, w: float, cids: list, constraint):
    """Built on first use, so that defining a strategy at import time asks no solver."""
    solver = _Boundary(env, pins, w)
    sides = [(c, h) for c in cids for h in (True, False) if solver.seed(c, h) is not None]
    if not sides:
        where = f"constraint {constraint!r}" if constraint else "any constraint"
        raise InvalidArgument(f"Expected a constraint with states within width={w!r} of its "
                              f"boundary, but {where} of {env.id} has none in the domain"
                              + (f" with fixed={pins!r}" if pins else ""))

    @st.composite
    def draw_boundary(draw):
        from .members import positional
        cid, holds = draw(st.sampled_from(sides))
        base = draw(states(env, fixed=pins))
        if solver.env is not env:                 # collections: in the solver's slots
            base = {k: v for k, v in positional(env, base).items()
                    if k in solver.env.spec.variables}
        spec = solver.env.spec
        fixed = solver.pins
        free = sorted(spec.constraints[cid].variables - set(fixed))
        if free:
            keep = draw(st.sampled_from(free))
            pin = {n: v for n, v in base.items() if n != keep and n not in fixed}
            found = solver.solve(cid, holds, pin)
            if found is None:                   # free every variable the constraint reads
                pin = {n: v for n, v in base.items()
                       if n not in spec.constraints[cid].variables and n not in fixed}
                found = solver.solve(cid, holds, pin)
            if found is not None:
                return found
        return dict(solver.seed(cid, holds))

    return draw_boundary()


# decisions --------------------------------------------------------------------------------
def decisions(envelope: Envelope, *, states: st.SearchStrategy[dict] | None = None,
              requests: Iterable[str | None] | None = None) -> st.SearchStrategy:
    """The controller's decisions (`Decision` objects, with `.state`) for drawn states and
    requests; requests default to no request (the nominal candidate) and every behaviour."""
    env = _envelope(envelope)
    if states is None:
        states = _states(env)
    elif not isinstance(states, st.SearchStrategy):
        raise InvalidArgument(f"Expected a strategy of states but got states={states!r}")
    if requests is None:
        reqs = [None, *env.spec.behaviours]
    else:
        if isinstance(requests, str) or not isinstance(requests, Iterable):
            raise InvalidArgument(f"Expected an iterable of behaviour names (or None) but got "
                                  f"requests={requests!r}")
        reqs = list(requests)
        bad = [r for r in reqs if r is not None and r not in env.spec.behaviours]
        if bad or not reqs:
            raise InvalidArgument(f"Expected requests from {', '.join(env.spec.behaviours)} "
                                  f"(or None) but got requests={requests!r}")
    return st.builds(lambda s, r: env.decide(s, request=r), states, st.sampled_from(reqs))

