"""The example test of docs/verify.md, run as written (keep the two in step)."""
from hypothesis import given, settings

import certexplain
from certexplain.testing import boundary_states, decisions
from conftest import CONSTRUCTION

env = certexplain.load(CONSTRUCTION)


@settings(max_examples=30, deadline=None)
@given(boundary_states(env, "proximity", width=0.01))
def test_a_worker_at_the_safety_zone_edge_stops_the_robot_or_not(state):
    d = env.decide(state)                   # the nominal candidate: continue
    inside = env.margins(state)["proximity"] < 0
    assert (d.behaviour == "stop") == inside
    if inside:
        assert d.binding == ("proximity",)


@settings(max_examples=50, deadline=None)
@given(decisions(env))
def test_manual_follow_only_with_a_guide_on_the_right(d):
    if d.behaviour == "manual_follow":
        assert d.state["human.guiding"] and d.state["human.side"] == "right"
