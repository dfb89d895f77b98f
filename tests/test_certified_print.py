"""Printed optima: a linear `optimal` answer is the certified optimum or a printed state
within 1e-9 relative of it, with its exact cost; JSON gives the proved lower bound as an
exact rational beside the float. Checked against the independent MILP oracle
(tests/milp_oracle.py) and the exact cost recomputed here from the printed state."""
from __future__ import annotations

import random
from fractions import Fraction

import pytest

from certexplain import Envelope
from certexplain.loader import load_text

from milp_oracle import oracle, permitted_now, random_case

REL = Fraction(1, 10 ** 9)


def _l1(env, case, state) -> Fraction:
    return sum(Fraction(env.spec.variables[v].cost) * abs(Fraction(state[v]) - Fraction(x0))
               for v, x0 in case.state_dict().items())


def _linf(env, case, state) -> Fraction:
    return max(Fraction(env.spec.variables[v].cost) * abs(Fraction(state[v]) - Fraction(x0))
               for v, x0 in case.state_dict().items())


@pytest.mark.parametrize("metric", ["l1", "linf"])
def test_printed_optimum_within_1e9_of_the_oracle(metric):
    rng = random.Random({"l1": 11, "linf": 12}[metric])
    compared = 0
    while compared < 30:
        case = random_case(rng)
        if permitted_now(case):
            continue
        env = Envelope(load_text(case.toml(), "oracle.toml"))
        ans = env.counterfactual(case.state_dict(), "go", metric=metric, timeout=10)
        status, want = oracle(case, metric)
        if status == "infeasible":
            assert ans.status == "infeasible"
            continue
        compared += 1
        assert ans.status == "optimal", (case.toml(), ans.to_json())
        js = ans.to_json()
        cost = Fraction(js["cost_exact"])
        lb = Fraction(js["lower_bound_exact"])
        assert cost == (_l1 if metric == "l1" else _linf)(env, case, ans.state)
        assert float(cost) == js["cost"] and js["lower_bound"] <= float(lb)
        assert lb <= cost <= lb + REL * cost + Fraction(1, 10 ** 12), (lb, cost)
        w = Fraction(want)                       # HiGHS's float optimum, to 1e-10 feasibility
        assert cost - w <= REL * abs(w) + Fraction(1, 10 ** 8), (case.toml(), cost, w)
        assert lb <= w + Fraction(1, 10 ** 8)
        assert env.permitted("go", ans.state)


def test_vertex_optimum_is_printed_within_1e9():
    """Two boundaries meet at the optimum (x3, x4) = (9.2, 16.5333...): the printed state is
    within 1e-9 relative of the closed-form cost 4.67 + 11.2633... = 15.9333..."""
    spec = """
[envelope]
id = "vertex"
version = "1"
[state.env]
x4 = { type = "real", range = [-20, 20], actionable = true }
[state.human]
x3 = { type = "real", range = [-20, 20], actionable = true }
[constraints.v1]
holds = "-1.5*env.x4 + 1.5*human.x3 <= -11"
[constraints.v2]
holds = "3*human.x3 - 1.5*env.x4 >= 2.8"
[behaviours]
vertex = { requires = ["v1", "v2"], fallback = "stop" }
stop = { terminal = true }
[policy]
nominal = "vertex"
"""
    env = Envelope(load_text(spec, "vertex.toml"))
    ans = env.counterfactual({"env.x4": 5.27, "human.x3": 13.87}, "vertex")
    # the vertex: x3 - x4 = -22/3 and 2 x3 - x4 = 28/15, from exact decimals of the constants
    x3 = Fraction(28, 15) + Fraction(22, 3)
    x4 = x3 + Fraction(22, 3)
    best = abs(x3 - Fraction(1387, 100)) + abs(x4 - Fraction(527, 100))
    cost = Fraction(ans.to_json()["cost_exact"])
    assert ans.status == "optimal"
    assert abs(cost - best) <= REL * best + Fraction(1, 10 ** 12), (float(cost), float(best))
    assert Fraction(ans.to_json()["lower_bound_exact"]) <= cost
