"""Why: the binding constraint with its values, thresholds and margins (the paper's turns),
and sufficient reasons that entail the decision and are subset-minimal (checked by an
independent z3 solver)."""
from __future__ import annotations

import pytest
import z3

from z3ref import Fresh
from hypothesis import HealthCheck, given, settings, strategies as st

from certexplain import Envelope
from certexplain.errors import QueryError
from certexplain.explain import sufficient_reason
from certexplain.loader import load_text
from conftest import COBOT_BASE, CONSTRUCTION_BASE


def entails(env, facts: dict, candidate: str, behaviour: str) -> bool:
    """Every in-domain state agreeing with facts gets `behaviour` (fresh z3 solver)."""
    f = Fresh(env)
    f.pin(facts)
    f.add(f.decision_of(candidate) != f.behaviour(behaviour))
    return f.check() == z3.unsat


def assert_sufficient_and_minimal(env, state, request=None):
    d = env.decide(state, request=request)
    a = env.why(state, request=request)
    assert a.behaviour == d.behaviour
    facts = a.sufficient_reason
    assert facts is not None and a.sufficient_minimal
    assert all(state[v] == x for v, x in facts.items())
    if env.spec.collections:                 # "with the same members present": the instance
        from certexplain.members import instance
        env = instance(env, state)
    assert entails(env, facts, d.candidate, d.behaviour)
    for v in facts:
        rest = {k: x for k, x in facts.items() if k != v}
        assert not entails(env, rest, d.candidate, d.behaviour), f"{v} is not needed"


def test_paper_why_stop_names_proximity(construction):
    s = dict(CONSTRUCTION_BASE, **{"human.x": 1.0})
    a = construction.why(s)
    assert a.behaviour == "stop"
    assert [f.id for f in a.binding] == ["proximity"]
    f = a.binding[0]
    assert f.thresholds == {"P.d_min": 1.5} and f.margin == pytest.approx(-0.5)
    assert f.values["separation"] == pytest.approx(1.0)
    assert "1.5 m" in a.text and "proximity" in a.text
    assert set(a.sufficient_reason) == {"human.x", "human.y", "robot.x", "robot.y"}


def test_paper_why_slow_names_visibility(construction):
    s = dict(CONSTRUCTION_BASE, **{"env.visibility": 0.52, "env.occluder": "forklift",
                                   "env.occluder_zone": "zone_c", "env.occluder_near": "column"})
    a = construction.why(s)
    assert a.behaviour == "slow" and [f.id for f in a.binding] == ["visibility"]
    assert a.binding[0].thresholds == {"P.v_min": 0.6}
    assert "0.52" in a.text and "0.6" in a.text
    assert "forklift" in a.text and "zone_c" in a.text and "column" in a.text
    assert "env.visibility" in a.sufficient_reason
    j = a.to_json()
    for key in ("behaviour", "binding", "active", "sufficient_reason", "text"):
        assert key in j
    assert j["binding"] == ["visibility"] and j["active"] == ["visibility"]
    assert j["constraints"]["visibility"]["values"] == {"env.visibility": 0.52}
    assert j["constraints"]["visibility"]["margin"] == pytest.approx(-0.08)


def test_why_candidate_kept(cobot):
    a = cobot.why(COBOT_BASE)
    assert a.behaviour == "fast" and a.binding == [] and a.active == []
    assert "fast" in a.text


def test_why_unknown_request(cobot):
    with pytest.raises(QueryError, match="fast, creep, safe_stop"):
        cobot.why(COBOT_BASE, request="run")


def test_bad_reading_has_no_sufficient_reason(cobot):
    s = dict(COBOT_BASE)
    s["env.tracking"] = None
    a = cobot.why(s)
    assert a.behaviour == "safe_stop" and a.sufficient_reason is None
    assert "env.tracking" in a.note and a.input_errors


def construction_states():
    return st.fixed_dictionaries({
        "human.x": st.floats(-3, 3).map(lambda v: round(v, 2)),
        "human.y": st.floats(-3, 3).map(lambda v: round(v, 2)),
        "human.side": st.sampled_from(["left", "right", "front", "back"]),
        "human.guiding": st.booleans(),
        "robot.speed": st.sampled_from([0.1, 0.25, 0.8]),
        "env.visibility": st.sampled_from([0.2, 0.3, 0.45, 0.52, 0.7, 0.95]),
    }).map(lambda d: dict(CONSTRUCTION_BASE, **d))


@settings(max_examples=50, deadline=None, suppress_health_check=list(HealthCheck))
@given(construction_states(), st.sampled_from([None, "manual_follow", "slow"]))
def test_construction_sufficient_reasons(construction, state, request):
    assert_sufficient_and_minimal(construction, state, request)


@settings(max_examples=20, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.floats(0, 12).map(lambda v: round(v, 1)), st.sampled_from(["walkway", "station", "inside"]),
       st.floats(0, 1).map(lambda v: round(v, 2)))
def test_cobot_sufficient_reasons(cobot, gap, area, conf):
    state = dict(COBOT_BASE, **{"human.gap": gap, "human.area": area, "env.tracking": conf})
    assert_sufficient_and_minimal(cobot, state)


TWO_WAYS = """
[envelope]
id = "two-ways"
version = "1"
[state.s]
a = { type = "bool" }
b = { type = "bool" }
c = { type = "int", range = [0, 3] }
[constraints.either]
holds = "s.a or (s.b and s.c >= 2)"
[behaviours]
go = { requires = ["either"], fallback = "halt" }
halt = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


def test_sufficient_reason_is_subset_minimal_not_just_small():
    env = Envelope(load_text(TWO_WAYS))
    s = {"s.a": True, "s.b": True, "s.c": 3}
    r = sufficient_reason(env, s, "go", "go")
    assert r.minimal and r.facts in ({"s.a": True}, {"s.b": True, "s.c": 3})
    assert_sufficient_and_minimal(env, s)
    assert_sufficient_and_minimal(env, {"s.a": False, "s.b": True, "s.c": 1})
