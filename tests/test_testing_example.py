"""The example test of docs/verify.md, run as written (keep the two in step)."""
from hypothesis import given, settings

import certexplain
from certexplain.testing import boundary_states, decisions
from conftest import CONSTRUCTION

env = certexplain.load(CONSTRUCTION)


@settings(max_examples=30, deadline=None)
@given(boundary_states(env, "proximity", width=0.01, fixed={"crew": []}))   # nobody else on site
def test_a_worker_at_the_safety_zone_edge_stops_the_robot_or_not(state):
    d = env.decide(state)                   # the nominal candidate: continue
    inside = env.margins(state)["proximity"] < 0
    assert (d.behaviour == "stop") == inside
    if inside:
        assert d.binding == ("proximity",)


def test_manual_follow_only_with_a_guide_on_the_right():
    """Requested manual follow, with the robot slow, the site visible and the worker within
    reach, so that manual follow is chosen often enough for the claim to be tested (and the
    test says so if it never is)."""
    import math
    from hypothesis import strategies as st
    from certexplain.testing import states
    near = states(env, fixed={"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.1,
                              "env.visibility": 0.9, "crew": []}).flatmap(     # one worker on site
        lambda s: st.tuples(st.floats(0.3, 1.2), st.floats(-3.2, 3.2), st.booleans(),
                            st.sampled_from(["right", "right", "left", "front", "back"])).map(
            lambda p: {**s, "human.x": p[0] * math.cos(p[1]), "human.y": p[0] * math.sin(p[1]),
                       "human.guiding": p[2], "human.side": p[3]}))
    followed = []

    @settings(max_examples=120, deadline=None)
    @given(decisions(env, states=near, requests=["manual_follow"]))
    def run(d):
        if d.behaviour == "manual_follow":
            followed.append(d)
            assert d.state["human.guiding"] and d.state["human.side"] == "right"

    run()
    assert followed, "manual follow was never chosen: the claim was not tested"
