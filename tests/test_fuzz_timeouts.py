"""Tiny solver budgets may weaken an answer, never falsify it: a timed-out counterfactual's
"proved lower bound" stays at or below the optimum that a full budget proves (issue 15,
item 1), and an `optimal` status always carries the optimum's cost."""
from __future__ import annotations

import pytest

from fuzzkit.bombs import L0_OPTIMUM, L0_STATE

TIGHT = [0.002, 0.005, 0.01, 0.02, 0.05]
FAR_FROM_MANUAL = {**L0_STATE, "human.x": -0.8557548116089464, "human.y": -4.984152500444741,
                   "human.side": "front", "human.guiding": True, "robot.speed": 0.008392495225152707,
                   "env.visibility": 0.46072352189391674}


def false_claims(env, state, target, metric, optimum, tries=3):
    out = []
    for timeout in TIGHT:
        for _ in range(tries):
            c = env.counterfactual(state, target, metric=metric, timeout=timeout)
            if c.lower_bound is not None and c.lower_bound > optimum * (1 + 1e-4) + 1e-6:
                out.append((timeout, c.status, c.cost, c.lower_bound))
            if c.status == "optimal" and c.cost > optimum * (1 + 1e-4) + 1e-6:
                out.append((timeout, c.status, c.cost, c.lower_bound))
    return out


def test_the_optima_are_what_a_full_budget_proves(construction):
    for state, optimum in [(L0_STATE, L0_OPTIMUM), (FAR_FROM_MANUAL, 2.0)]:
        c = construction.counterfactual(state, "manual_follow", metric="l0", timeout=30)
        assert c.status == "optimal" and c.cost == optimum
        assert construction.decide(c.state, request="manual_follow").behaviour == "manual_follow"


@pytest.mark.parametrize("metric", ["l1", "linf", "l2"])
def test_timed_out_answers_claim_no_more_than_the_optimum(construction, metric):
    full = construction.counterfactual(L0_STATE, "manual_follow", metric=metric, timeout=30)
    assert full.status == "optimal"
    assert false_claims(construction, L0_STATE, "manual_follow", metric, full.cost, tries=1) == []


@pytest.mark.parametrize("state, optimum", [(L0_STATE, L0_OPTIMUM), (FAR_FROM_MANUAL, 2.0)],
                         ids=["3 changes away", "2 changes away"])
def test_timed_out_l0_answers_claim_no_more_than_the_optimum(construction, state, optimum):
    assert false_claims(construction, state, "manual_follow", "l0", optimum) == []
