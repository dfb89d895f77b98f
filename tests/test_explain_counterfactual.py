"""Counterfactuals: each permits its target (runtime evaluator and z3), changes only
actionable variables, stays in range, is no costlier than a brute-force grid search, and
its certificate status means what it says."""
from __future__ import annotations

import itertools
import json

import pytest
import z3

from z3ref import Fresh
from hypothesis import HealthCheck, given, settings, strategies as st

from certexplain import Envelope
from certexplain.errors import QueryError
from certexplain.loader import load_text
from conftest import COBOT_BASE, CONSTRUCTION_BASE

SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=list(HealthCheck))


def z3_permits(env, state, behaviour) -> bool:
    """An independent z3 check on the exact values: fresh solver, every variable pinned."""
    f = Fresh(env, domain=False)
    f.pin(state, list(env.spec.variables))
    f.add(z3.Not(f.permitted(behaviour)))
    return f.check() == z3.unsat


def reachable(env, state, constraints) -> bool:
    """Can the actionable variables (in range) make all `constraints` hold? (fresh z3)"""
    f = Fresh(env)
    f.add(*[f.holds(c) for c in constraints])
    f.pin(state, [v for v, var in env.spec.variables.items() if not var.actionable])
    return f.check() == z3.sat


def assert_certified(env, base, ans, target):
    assert ans.status in ("optimal", "feasible")
    st_ = json.loads(json.dumps(ans.to_json()["state"]))        # exactly as printed
    assert env.permitted(target, st_)
    assert all(env.margins(st_)[c] >= 0 for c in env.spec.behaviours[target].requires)
    assert z3_permits(env, st_, target)
    for v, var in env.spec.variables.items():
        if not var.actionable:
            assert st_[v] == base[v], v
        if var.range is not None:
            assert var.range[0] <= st_[v] <= var.range[1]
    for v, ch in ans.changes.items():
        assert env.spec.variables[v].actionable
        assert ch["from"] == base[v] and ch["to"] == st_[v] != base[v]
    assert ans.lower_bound is None or ans.lower_bound <= ans.cost + 1e-12
    if ans.status == "optimal":
        assert ans.cost - ans.lower_bound <= 1e-6 + 1e-4 * ans.cost + 1e-12


def l1(env, base, s):
    total = 0.0
    for v, var in env.spec.variables.items():
        if s[v] != base[v]:
            total += var.cost * (abs(s[v] - base[v]) if var.type.numeric else 1)
    return total


# -- the tests' cobot cell (tests/envelopes/palletiser.toml) -------------------------------
@pytest.mark.parametrize("overrides,cost", [({"human.gap": 1.0}, 0.6),
                                            ({"human.gap": 1.0, "human.area": "inside"}, 3.6)])
def test_cobot_numbers(cobot, overrides, cost):
    base = dict(COBOT_BASE, **overrides)
    ans = cobot.counterfactual(base, "fast")
    assert ans.status == "optimal"
    assert ans.cost == pytest.approx(cost, abs=1e-6)
    assert ans.state["human.gap"] == 1.6                # short decimals, exactly the boundary
    assert_certified(cobot, base, ans, "fast")
    assert l1(cobot, base, ans.state) == pytest.approx(ans.cost, abs=1e-9)


def test_untracked_is_infeasible_with_cores(cobot):
    base = dict(COBOT_BASE, **{"env.tracking": 0.3})
    ans = cobot.counterfactual(base, "fast")
    assert ans.status == "infeasible"
    assert ans.blocking_cores == [("tracked",)]
    assert ans.state is None and ans.cost is None
    j = ans.to_json()
    for key in ("status", "cost", "changes", "state", "lower_bound", "blocking_cores", "alternatives"):
        assert key in j


def test_already_permitted_costs_nothing(cobot):
    ans = cobot.counterfactual(COBOT_BASE, "fast")
    assert ans.status == "optimal" and ans.cost == 0 and ans.changes == {}


def test_metrics_on_cobot(cobot):
    base = dict(COBOT_BASE, **{"human.gap": 1.0, "human.area": "inside"})
    l0 = cobot.counterfactual(base, "fast", metric="l0")
    assert l0.status == "optimal" and l0.cost == 2 and l0.lower_bound == 2
    linf = cobot.counterfactual(base, "fast", metric="linf")
    assert linf.status == "optimal" and linf.cost == pytest.approx(3.0)
    for a in (l0, linf):
        assert_certified(cobot, base, a, "fast")


def test_bad_readings_are_never_guessed(cobot):
    base = dict(COBOT_BASE, **{"human.gap": 1.0})
    del base["env.tracking"]
    ans = cobot.counterfactual(base, "fast")
    assert ans.status == "unknown" and ans.state is None
    assert "env.tracking" in ans.reason
    assert ans.input_errors[0]["variable"] == "env.tracking"


def test_timeout_is_unknown(construction):
    base = dict(CONSTRUCTION_BASE, **{"human.x": 1.0})
    ans = construction.counterfactual(base, "continue", timeout=1e-9)
    assert ans.status == "unknown"


def test_bad_questions(cobot):
    with pytest.raises(QueryError, match="fast"):
        cobot.counterfactual(COBOT_BASE, "sprint")
    with pytest.raises(QueryError, match="l1"):
        cobot.counterfactual(COBOT_BASE, "fast", metric="l3")


AREAS = ["walkway", "station", "inside"]


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.integers(0, 1200).map(lambda v: v / 100), st.sampled_from(AREAS),
       st.sampled_from([0.3, 0.74, 0.75, 0.9]), st.sampled_from(["fast", "creep"]),
       st.sampled_from(["l1", "l0", "linf", "l2"]))
def test_cobot_counterfactuals_match_grid(cobot, gap, area, conf, target, metric):
    base = dict(COBOT_BASE, **{"human.gap": gap, "human.area": area, "env.tracking": conf})
    ans = cobot.counterfactual(base, target, metric=metric)
    grid = {"human.gap": [i / 100 for i in range(1201)], "human.area": AREAS}
    feasible = []
    for g_, a_ in itertools.product(grid["human.gap"], grid["human.area"]):
        s = dict(base, **{"human.gap": g_, "human.area": a_})
        if cobot.permitted(target, s):
            feasible.append(s)
    if not feasible:
        assert ans.status == "infeasible" and ans.blocking_cores == [("tracked",)]
        return
    assert ans.status == "optimal", ans.reason
    assert_certified(cobot, base, ans, target)

    def cost(s):
        dd = abs(s["human.gap"] - gap)
        zc = 3.0 if s["human.area"] != area else 0.0
        return {"l1": dd + zc, "linf": max(dd, zc), "l2": dd + zc,
                "l0": (dd > 0) + (zc > 0)}[metric]
    best = min(cost(s) for s in feasible)
    assert ans.cost <= best + 1e-6 + 1e-4 * best + 1e-9
    assert ans.cost == pytest.approx(best, abs=1e-4 + 1e-4 * best)


# -- properties on the construction envelope ---------------------------------------------
def construction_states():
    return st.fixed_dictionaries({
        "human.x": st.floats(-3, 3).map(lambda v: round(v, 3)),
        "human.y": st.floats(-3, 3).map(lambda v: round(v, 3)),
        "human.side": st.sampled_from(["left", "right", "front", "back"]),
        "human.guiding": st.booleans(),
        "robot.x": st.floats(-1, 1).map(lambda v: round(v, 2)),
        "robot.y": st.floats(-1, 1).map(lambda v: round(v, 2)),
        "robot.speed": st.sampled_from([0.1, 0.25, 0.8]),
        "env.visibility": st.sampled_from([0.2, 0.3, 0.45, 0.52, 0.7, 0.95]),
    }).map(lambda d: dict(CONSTRUCTION_BASE, **d))


@SETTINGS
@given(construction_states(), st.sampled_from(["continue", "slow", "pause", "manual_follow"]),
       st.sampled_from(["l1", "linf", "l0"]))
def test_construction_counterfactuals_are_certified(construction, base, target, metric):
    ans = construction.counterfactual(base, target, metric=metric)
    if ans.status == "infeasible":
        assert ans.blocking_cores
        for core in ans.blocking_cores:
            assert not reachable(construction, base, core)
        assert not reachable(construction, base, construction.spec.behaviours[target].requires)
        return
    assert ans.status == "optimal", ans.reason
    assert_certified(construction, base, ans, target)


@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
@given(construction_states())
def test_l2_is_certified(construction, base):
    ans = construction.counterfactual(base, "pause", metric="l2")
    if ans.status != "infeasible":
        assert ans.status in ("optimal", "feasible")
        assert_certified(construction, base, ans, "pause")


def test_paper_step_back_alternatives(construction):
    base = dict(CONSTRUCTION_BASE, **{"human.x": 1.0, "human.y": 0.3})
    ans = construction.counterfactual(base, "continue", k=3)
    assert ans.status == "optimal"
    assert set(ans.changes) == {"human.x"}                  # step back: cheaper than aside
    assert ans.alternatives, "stepping aside is another way"
    seen = [set(ans.changes)]
    for alt in ans.alternatives:
        assert alt.status in ("optimal", "feasible")
        assert all(not s <= set(alt.changes) for s in seen)  # keeps something of each earlier answer
        seen.append(set(alt.changes))
        st_ = json.loads(json.dumps(alt.to_json()["state"]))
        assert construction.permitted("continue", st_) and z3_permits(construction, st_, "continue")
        assert alt.cost >= ans.cost - 1e-9


# -- brute force on small envelopes -------------------------------------------------------
DISC = """
[envelope]
id = "disc"
version = "1"
[parameters]
r = { value = 1.0 }
[state.h]
x = { type = "real", range = [-2, 2], actionable = true }
y = { type = "real", range = [-2, 2], actionable = true, cost = 2.0 }
flag = { type = "bool", actionable = true, cost = 0.3 }
[state.o]
cx = { type = "real", range = [-1, 1] }
[define]
dist = "sqrt((h.x - o.cx)**2 + h.y**2)"
[constraints.out]
holds = "dist >= P.r"
[constraints.band]
holds = "h.x - h.y <= 1.5 or h.flag"
[behaviours]
go = { requires = ["out", "band"], fallback = "halt" }
halt = { requires = [], terminal = true }
[policy]
nominal = "go"
"""

LINE = """
[envelope]
id = "line"
version = "1"
[parameters]
a = { value = 0.5 }
[state.h]
x = { type = "real", range = [0, 4], actionable = true }
n = { type = "int", range = [0, 5], actionable = true, cost = 0.25 }
mode = { type = "enum", values = ["a", "b", "c"], actionable = true, cost = 0.7 }
[state.o]
k = { type = "real", range = [0, 2] }
[constraints.sum]
holds = "h.x + h.n >= 2 + o.k"
[constraints.mode_ok]
holds = "h.mode != 'a' or h.x >= 3"
[constraints.cap]
holds = "h.x <= 3.5"
[behaviours]
go = { requires = ["sum", "mode_ok", "cap"], fallback = "halt" }
halt = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


@pytest.fixture(scope="module")
def disc():
    return Envelope(load_text(DISC))


@pytest.fixture(scope="module")
def line():
    return Envelope(load_text(LINE))


def grid_best(env, base, target, axes):
    best = None
    names = list(axes)
    for combo in itertools.product(*(axes[n] for n in names)):
        s = dict(base)
        s.update(zip(names, combo))
        if env.permitted(target, s):
            c = l1(env, base, s)
            best = c if best is None else min(best, c)
    return best


@settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.floats(-0.9, 0.9).map(lambda v: round(v, 2)), st.floats(-0.9, 0.9).map(lambda v: round(v, 2)),
       st.floats(-0.5, 0.5).map(lambda v: round(v, 2)), st.booleans())
def test_disc_no_costlier_than_grid(disc, x, y, cx, flag):
    base = {"h.x": x, "h.y": y, "h.flag": flag, "o.cx": cx}
    ans = disc.counterfactual(base, "go")
    assert ans.status == "optimal"
    assert_certified(disc, base, ans, "go")
    step = 0.02
    grid = [round(-2 + i * step, 10) for i in range(int(4 / step) + 1)]
    best = grid_best(disc, base, "go", {"h.x": grid, "h.y": grid, "h.flag": [False, True]})
    tol = 1e-6 + 1e-4 * best
    assert ans.cost <= best + tol                       # never costlier than the grid
    assert ans.cost >= best - 3 * step - tol           # and the grid is that close to it


@settings(max_examples=20, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.floats(0, 4).map(lambda v: round(v, 2)), st.integers(0, 5), st.sampled_from(["a", "b", "c"]),
       st.floats(0, 2).map(lambda v: round(v, 2)))
def test_line_matches_grid(line, x, n, mode, k):
    base = {"h.x": x, "h.n": n, "h.mode": mode, "o.k": k}
    ans = line.counterfactual(base, "go")
    grid = sorted({round(i * 0.01, 2) for i in range(401)} | {x})
    best = grid_best(line, base, "go", {"h.x": grid, "h.n": list(range(6)), "h.mode": ["a", "b", "c"]})
    if best is None:
        assert ans.status == "infeasible"
        return
    assert ans.status == "optimal"
    assert_certified(line, base, ans, "go")
    # breakpoints are multiples of 0.01, but float64 may miss one at equality (1.39 + 1 <
    # 2.39), so the grid's best is within one grid step of the certified optimum
    tol = 1e-6 + 1e-4 * best
    assert best - 0.01 - tol <= ans.cost <= best + tol


STRICT = """
[envelope]
id = "strict"
version = "1"
[parameters]
a = { value = 1.2 }
[state.h]
d = { type = "real", range = [0, 10], actionable = true }
n = { type = "int", range = [0, 10], actionable = true, cost = 0.3 }
[state.o]
q = { type = "real", range = [0, 10] }
[constraints.far]
holds = "h.d > P.a"
[constraints.prod]
holds = "h.d * h.n >= o.q"
[constraints.ratio]
holds = "h.d / (h.n + 1) <= 2"
[behaviours]
go = { requires = ["far"], fallback = "halt" }
go2 = { requires = ["far", "prod", "ratio"], fallback = "halt" }
halt = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


@pytest.mark.parametrize("target,metric,cost", [
    ("go", "l1", 0.2), ("go", "linf", 0.2), ("go", "l0", 1), ("go", "l2", 0.2),
    ("go2", "l1", 1.1), ("go2", "linf", 0.6), ("go2", "l0", 2), ("go2", "l2", 0.61 ** 0.5)])
def test_strict_bounds_and_integer_products(target, metric, cost):
    """An infimum that is not attained (h.d > 1.2) and a product with an integer: the answer
    lies strictly inside, within the tolerance of the infimum, and re-checks as printed."""
    env = Envelope(load_text(STRICT))
    base = {"h.d": 1.0, "h.n": 0, "o.q": 3.0}
    ans = env.counterfactual(base, target, metric=metric)
    assert ans.status == "optimal"
    assert_certified(env, base, ans, target)
    assert ans.state["h.d"] > 1.2 and isinstance(ans.state["h.n"], int)
    assert cost - 1e-9 <= ans.cost <= cost + 1e-6 + 1e-4 * cost


@settings(max_examples=10, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.floats(-0.9, 0.9).map(lambda v: round(v, 2)), st.floats(-0.9, 0.9).map(lambda v: round(v, 2)),
       st.floats(-0.5, 0.5).map(lambda v: round(v, 2)))
def test_disc_l2_no_costlier_than_grid(disc, x, y, cx):
    """l2 through IPOPT (multi-start: the outside of a disc is not convex), proved by z3."""
    base = {"h.x": x, "h.y": y, "h.flag": True, "o.cx": cx}
    ans = disc.counterfactual(base, "go", metric="l2")
    assert ans.status == "optimal"
    assert_certified(disc, base, ans, "go")
    step = 0.02
    grid = [round(-2 + i * step, 10) for i in range(int(4 / step) + 1)]
    best = None
    for gx, gy in itertools.product(grid, grid):
        s = dict(base, **{"h.x": gx, "h.y": gy})
        if disc.permitted("go", s):
            c = ((gx - x) ** 2 + (2 * (gy - y)) ** 2) ** 0.5
            best = c if best is None else min(best, c)
    assert ans.cost <= best + 1e-6 + 1e-4 * best
    assert ans.cost >= best - 3 * step


SSM_STATE = {"human.x": 0.5, "human.y": 0.3, "robot.x": 0.0, "robot.y": 0.0, "robot.speed": 1.0}


@pytest.mark.parametrize("metric", ["l0", "linf", "l2"])
def test_euclidean_separation_counterfactuals_are_proved_optimal(metric):
    """ISO/TS 15066 speed and separation (a Euclidean distance against a quadratic in the
    speed): comparisons of the root are squared away before z3 sees them, so the optimum
    is proved, not only found."""
    import math
    from pathlib import Path
    env = Envelope(load_text((Path(__file__).resolve().parent.parent / "specs" /
                              "ssm_iso15066.toml").read_text(), "ssm.toml"))
    ans = env.counterfactual(SSM_STATE, "full_speed", metric=metric)
    assert ans.status == "optimal", ans.reason
    assert_certified(env, SSM_STATE, ans, "full_speed")
    assert ans.lower_bound <= ans.cost <= ans.lower_bound + 1e-4 * ans.cost + 1e-6
    # closed form: at 1.0 m/s the protective distance is 1.198 m; moving the human along x
    # alone needs x = sqrt(1.198^2 - 0.3^2), a cost of 0.65983 in l1 (and one change, l0)
    alone = math.sqrt(1.198 ** 2 - 0.3 ** 2) - 0.5
    if metric == "l0":
        assert ans.cost == 1 and len(ans.changes) == 1
    else:
        assert ans.cost <= alone + 1e-4               # never worse than that move


def test_euclidean_l1_counterfactual_is_never_coarser_than_what_was_found():
    """When the nonlinear lower-bound proof times out the answer is `feasible`, but printed
    at the precision of the optimum found (it once printed a one-digit state, cost 2.2)."""
    import math
    from pathlib import Path
    env = Envelope(load_text((Path(__file__).resolve().parent.parent / "specs" /
                              "ssm_iso15066.toml").read_text(), "ssm.toml"))
    ans = env.counterfactual(SSM_STATE, "full_speed", metric="l1", timeout=2)
    assert ans.status in ("optimal", "feasible")
    assert_certified(env, SSM_STATE, ans, "full_speed")
    assert ans.cost <= math.sqrt(1.198 ** 2 - 0.3 ** 2) - 0.5 + 1e-3
