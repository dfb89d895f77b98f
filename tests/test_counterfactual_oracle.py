"""Linear counterfactuals against an independent MILP oracle (tests/milp_oracle.py): on
random envelopes with disjunctions, the certified answers of every metric agree with a
hand-written HiGHS model of the same question; and the cases an earlier comparison found
(l0 counts after rounding, vertex optima, sideways dust, answers that depended on earlier
questions, timeouts) stay fixed."""
from __future__ import annotations

import random
from fractions import Fraction

import pytest

from certexplain import Envelope
from certexplain.loader import load_text

from milp_oracle import oracle, permitted_now, random_case

TOL = lambda c: 1e-6 + 1e-4 * abs(c)


def _env(case):
    return Envelope(load_text(case.toml(), "oracle.toml"))


@pytest.mark.parametrize("metric", ["l1", "linf", "l0"])
def test_random_linear_envelopes_agree_with_the_milp_oracle(metric):
    rng = random.Random({"l1": 1, "linf": 2, "l0": 3}[metric])
    compared = 0
    while compared < 40:
        case = random_case(rng)
        if permitted_now(case):
            continue
        env = _env(case)
        ans = env.counterfactual(case.state_dict(), "go", metric=metric, timeout=10)
        status, want = oracle(case, metric)
        compared += 1
        if status == "infeasible":
            assert ans.status == "infeasible", (case.toml(), ans.to_json())
            continue
        assert ans.status == "optimal", (case.toml(), case.state, ans.to_json())
        assert env.permitted("go", ans.state)
        changed = [v for v in case.names if ans.state[v] != case.state_dict()[v]]
        assert sorted(ans.changes) == sorted(changed)
        assert all(env.spec.variables[v].actionable for v in changed)
        if metric == "l0":
            k, l1 = want
            assert ans.cost == k == len(changed), (case.toml(), case.state, ans.to_json())
            got_l1 = sum(env.spec.variables[v].cost * abs(ans.state[v] - case.state_dict()[v])
                         for v in case.names)
            assert got_l1 <= l1 + 2 * TOL(l1) + 1e-9, (case.toml(), case.state, got_l1, l1)
        else:
            assert abs(ans.cost - want) <= 2 * TOL(want) + 1e-9, (case.toml(), case.state, ans.cost, want)
            assert ans.lower_bound <= want + 1e-9


VERTEX = """
[envelope]
id = "vertex"
version = "1"
[state.env]
x0 = { type = "real", range = [-20, 20], actionable = true }
x4 = { type = "real", range = [-20, 20], actionable = true }
[state.human]
x3 = { type = "real", range = [-20, 20], actionable = true }
y  = { type = "real", range = [-20, 20], actionable = true }
[constraints.c]
holds = "-2*env.x0 + 1.5*human.x3 >= 34"
[constraints.v1]
holds = "-1.5*env.x4 + 1.5*human.x3 <= -11"
[constraints.v2]
holds = "3*human.x3 - 1.5*env.x4 >= 2.8"
[behaviours]
go = { requires = ["c"], fallback = "stop" }
vertex = { requires = ["v1", "v2"], fallback = "stop" }
stop = { terminal = true }
[policy]
nominal = "go"
"""


@pytest.fixture(scope="module")
def vertex():
    return Envelope(load_text(VERTEX, "vertex.toml"))


def test_l0_count_is_the_number_of_variables_changed_as_printed(vertex):
    s = {"env.x0": -7.17, "human.x3": 2.51, "env.x4": 5.27, "human.y": 0.0}
    ans = vertex.counterfactual(s, "go", metric="l0")
    assert ans.status == "optimal" and ans.cost == 1.0 == len(ans.changes)
    assert ans.lower_bound == 1.0


def test_a_vertex_optimum_prints_within_1e9_of_the_optimum(vertex):
    """The optimum (9.2, 16.5333...) sits on two boundaries: the printed state re-checks and
    costs within 1e-9 relative of 4.67 + 11.2633... (a linear question's tolerance)."""
    s = {"env.x0": 0.0, "human.x3": 13.87, "env.x4": 5.27, "human.y": 0.0}
    ans = vertex.counterfactual(s, "vertex", metric="l1")
    assert ans.status == "optimal"
    best = (Fraction(1387, 100) - Fraction(46, 5)) + (Fraction(248, 15) - Fraction(527, 100))
    assert abs(Fraction(ans.to_json()["cost_exact"]) - best) <= best / 10 ** 9, ans.changes
    assert vertex.permitted("vertex", ans.state)


def test_no_sideways_moves(construction):
    from conftest import CONSTRUCTION_BASE
    s = dict(CONSTRUCTION_BASE, **{"human.x": 1.0, "human.y": 0.0})
    for metric in ("l1", "l0", "l2"):
        ans = construction.counterfactual(s, "continue", metric=metric)
        assert ans.status == "optimal" and list(ans.changes) == ["human.x"], (metric, ans.changes)
        assert ans.state["human.y"] == 0.0


def test_answers_do_not_depend_on_earlier_questions(vertex, construction):
    from conftest import CONSTRUCTION_BASE
    s = {"env.x0": 0.0, "human.x3": 13.87, "env.x4": 5.27, "human.y": 0.0}
    fresh = Envelope(load_text(VERTEX, "vertex.toml")).counterfactual(s, "vertex", metric="linf")
    construction.counterfactual(dict(CONSTRUCTION_BASE, **{"human.x": 1.2}), "continue", metric="l2")
    vertex.counterfactual({"env.x0": 3.0, "human.x3": 1.0, "env.x4": 0.0, "human.y": 0.0}, "go", metric="l0")
    vertex.counterfactual(s, "vertex", metric="l1")
    again = vertex.counterfactual(s, "vertex", metric="linf")
    assert (again.status, again.cost, again.changes) == (fresh.status, fresh.cost, fresh.changes)


def test_a_timeout_weakens_the_answer_but_never_invents_a_bound(construction):
    """A budget too small to prove anything may give `feasible` or `unknown`, never a
    bound that was not proved (how closely the budget is kept: benchmarks/bench_counterfactual.py)."""
    from conftest import CONSTRUCTION_BASE
    s = dict(CONSTRUCTION_BASE, **{"human.x": 3.0, "human.side": "left", "robot.speed": 0.2})
    for metric in ("l0", "l1", "l2"):
        ans = construction.counterfactual(s, "manual_follow", metric=metric, timeout=0.01)
        if ans.status == "optimal":
            assert ans.lower_bound is not None and ans.cost - ans.lower_bound <= 1e-6 + 1e-4 * ans.cost
        elif ans.status == "feasible":
            assert ans.lower_bound is None or ans.lower_bound < ans.cost
        if ans.state is not None:
            assert construction.permitted("manual_follow", ans.state)
        full = construction.counterfactual(s, "manual_follow", metric=metric)
        assert full.status == "optimal"
        if ans.lower_bound is not None:
            assert ans.lower_bound <= full.cost + 1e-9


def test_k_alternatives_are_different_regions_each_optimal(construction):
    from conftest import CONSTRUCTION_BASE
    s = dict(CONSTRUCTION_BASE, **{"human.x": 1.0, "human.y": 0.0})
    ans = construction.counterfactual(s, "continue", metric="linf", k=4)
    answers = [ans] + ans.alternatives
    assert len(answers) == 3
    moved = [frozenset(a.changes) for a in answers]
    assert len(set(moved)) == 3
    assert moved[0] == {"human.x", "human.y"}
    costs = [a.cost for a in answers]
    assert costs == sorted(costs)
    for a in answers:
        assert a.status == "optimal" and construction.permitted("continue", a.state)
        held = {v: s[v] for v in ("human.x", "human.y") if v not in a.changes}
        region = construction.counterfactual(dict(s, **held), "continue", metric="linf")
        assert region.cost <= a.cost + 1e-9


def test_lower_bounds_are_rational_bounds_not_rounded_up(vertex):
    s = {"env.x0": 0.0, "human.x3": 13.87, "env.x4": 5.27, "human.y": 0.0}
    ans = vertex.counterfactual(s, "vertex", metric="l1")
    assert Fraction(ans.lower_bound) <= Fraction(4.67) + Fraction(11.26333333333333333)
