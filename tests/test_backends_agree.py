"""Property: the runtime evaluator, the numpy backend and the z3 encoding agree.

Numeric semantics pinned here (see README "Numbers"): the runtime computes in float64,
z3 in exact rationals on the same binary64 inputs. A comparison of a reading with a
parameter or constant involves no rounding, so the two agree exactly, boundary included.
Where arithmetic intervenes (the separation's sqrt of a sum of squares), float64 rounding
can move a result by a few ulps; the backends must agree whenever |margin| > 1e-9."""
from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from z3ref import Fresh

from conftest import COBOT_BASE, CONSTRUCTION_BASE
from certexplain.views import PointView

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def value_strategy(var):
    k = var.type.kind
    if k == "real":
        lo, hi = var.range
        return st.floats(lo, hi, allow_nan=False)
    if k == "int":
        return st.integers(int(var.range[0]), int(var.range[1]))
    if k == "bool":
        return st.booleans()
    return st.sampled_from(var.type.values)


def in_domain(env):
    return st.fixed_dictionaries({n: value_strategy(v) for n, v in env.spec.variables.items()})


def near(x, lo, hi):
    """Values at, and a few ulps / small steps around, x (kept in range)."""
    steps = [0.0, math.ulp(x) if x else 5e-324, 1e-12, 1e-9, 1e-6]
    cands = {min(hi, max(lo, x + s)) for s in steps} | {min(hi, max(lo, x - s)) for s in steps}
    return st.sampled_from(sorted(cands))


def boundary_construction(env):
    """States near the proximity / visibility / speed / guidance boundaries."""
    P = {p.name: p.value for p in env.spec.parameters.values()}
    angle = st.floats(0, 2 * math.pi)
    radius = st.sampled_from([P["d_min"], P["guide_radius"], P["guide_min"]])

    @st.composite
    def build(draw):
        s = draw(in_domain(env))
        r = draw(radius) + draw(st.sampled_from([0.0, 1e-15, -1e-15, 1e-9, -1e-9, 1e-6, -1e-6]))
        a = draw(angle)
        s["robot.x"], s["robot.y"] = draw(st.floats(-20, 20)), draw(st.floats(-20, 20))
        s["human.x"] = s["robot.x"] + r * math.cos(a)
        s["human.y"] = s["robot.y"] + r * math.sin(a)
        s["env.visibility"] = draw(near(draw(st.sampled_from([P["v_min"], P["v_slow"], P["v_guide"]])), 0, 1))
        s["robot.speed"] = draw(near(P["follow_speed"], 0, 2))
        return s
    return build()


def boundary_cobot(env):
    P = {p.name: p.value for p in env.spec.parameters.values()}

    @st.composite
    def build(draw):
        s = draw(in_domain(env))
        s["human.gap"] = draw(near(draw(st.sampled_from([P["gap_full"], P["gap_halt"]])), 0, 12))
        s["env.tracking"] = draw(near(P["track_min"], 0, 1))
        return s
    return build()


def exact_comparison(c) -> bool:
    """A constraint whose atoms compare a reading with a parameter/constant directly."""
    from certexplain.ir import iter_nodes
    return not any(n.op in ("add", "sub", "mul", "div", "sqrt", "pow") for n in iter_nodes(c.holds))


def z3_holds(env, state, cid) -> bool:
    """Does cid hold in state, decided by z3 on the exact values of the readings?"""
    import z3
    f = Fresh(env, domain=False)
    f.pin(state, sorted(env.spec.constraints[cid].variables))
    f.add(z3.Not(f.holds(cid)))
    return f.check() == z3.unsat


def assert_agree(env, state):
    """The point backends (declared uncertainties set aside: tests/test_uncertainty.py has the box)."""
    d = PointView(env).decide(state)
    cols = {k: np.array([v]) for k, v in state.items()}
    b = env.decide_batch(cols, points=True)
    assert b.behaviour[0] == d.behaviour
    for cid, m in d.margins.items():
        c = env.spec.constraints[cid]
        assert bool(b.holds[cid][0]) == (m >= 0), cid
        assert b.margins[cid][0] == m or math.isclose(b.margins[cid][0], m, rel_tol=1e-12, abs_tol=1e-12)
        if exact_comparison(c) or abs(m) > 1e-9:
            assert z3_holds(env, state, cid) == (m >= 0), (cid, m, state)


@SETTINGS
@given(data=st.data())
def test_construction_random_states(construction, data):
    assert_agree(construction, data.draw(in_domain(construction)))


@SETTINGS
@given(data=st.data())
def test_construction_boundary_states(construction, data):
    assert_agree(construction, data.draw(boundary_construction(construction)))


@SETTINGS
@given(data=st.data())
def test_cobot_random_and_boundary_states(cobot, data):
    assert_agree(cobot, data.draw(in_domain(cobot)))
    assert_agree(cobot, data.draw(boundary_cobot(cobot)))


def test_exact_boundary_is_inclusive_everywhere(cobot, construction):
    """At equality a non-strict constraint holds, in every backend."""
    s = {**COBOT_BASE, "human.gap": 1.6}
    assert_agree(cobot, s)
    assert cobot.decide(s).margins["wide"] == 0.0
    s = {**CONSTRUCTION_BASE, "env.visibility": 0.6}
    assert construction.decide(s).behaviour == "continue"
    assert_agree(construction, s)


def test_batch_matches_single_on_many_states(construction):
    rng = np.random.default_rng(7)
    n = 500
    cols = {}
    for name, var in construction.spec.variables.items():
        k = var.type.kind
        if k in ("real", "int"):
            cols[name] = rng.uniform(*var.range, n)
        elif k == "bool":
            cols[name] = rng.random(n) < 0.5
        else:
            cols[name] = rng.choice(var.type.values, n)
    cols["human.x"] = cols["robot.x"] + rng.uniform(-3, 3, n)
    cols["human.y"] = cols["robot.y"] + rng.uniform(-3, 3, n)
    b = construction.decide_batch(cols)
    for i in range(n):
        s = {k: (v[i].item()) for k, v in cols.items()}
        assert construction.decide(s).behaviour == b.behaviour[i]
    for req in ("continue", "manual_follow"):
        b = construction.decide_batch(cols, request=req)
        for i in range(0, n, 7):
            s = {k: (v[i].item()) for k, v in cols.items()}
            assert construction.decide(s, request=req).behaviour == b.behaviour[i]
