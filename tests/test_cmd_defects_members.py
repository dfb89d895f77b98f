"""Issue 21: why-not over boxes fills a per-member `says` from the binding member (the one
with the smallest margin), as `why` does; it printed "(? is ? m away)"."""
from __future__ import annotations

import math

import pytest

import certexplain
from conftest import CONSTRUCTION_BASE, ENVELOPES, SHIPPED_CONSTRUCTION


@pytest.fixture(scope="module")
def shipped():
    return certexplain.load(SHIPPED_CONSTRUCTION)


@pytest.fixture(scope="module")
def crew():
    return certexplain.load(ENVELOPES / "crew.toml")


def test_shipped_crew_proximity_names_the_member(shipped):
    s = dict(CONSTRUCTION_BASE, crew=[{"id": "ana", "x": 1.0, "y": 0.0}])
    w = shipped.why_not(s, "continue")
    f = next(f for f in w.violated if f.id == "crew_proximity")
    assert "?" not in f.says and "?" not in w.text
    assert f.says == "keep 1.5 m between me and everyone (ana is 1.0 m away)"
    assert w.to_json()["members"] == {"crew_proximity": ["ana"]}
    y = shipped.why(s)
    assert y.constraints["crew_proximity"].says == f.says


def test_binding_member_is_the_one_with_the_smallest_margin(crew):
    workers = [{"id": "far", "x": 1.2, "y": 0.0, "zone": "aisle", "vest": False, "carrying": 0},
               {"id": "near", "x": 0.0, "y": 0.9, "zone": "aisle", "vest": False, "carrying": 0},
               {"id": "mid", "x": -1.1, "y": 0.0, "zone": "aisle", "vest": False, "carrying": 0}]
    # an interval reading of the robot's position: the controller decides over the box
    s = {"robot.x": {"lo": -0.01, "hi": 0.01}, "robot.y": 0.0, "robot.speed": 0.1,
         "workers": workers, "forklifts": []}
    w = crew.why_not(s, "work")
    assert w.to_json()["robust"] is True
    f = next(f for f in w.violated if f.id == "clearance")
    seps = {m["id"]: math.hypot(m["x"], m["y"]) for m in workers}      # at the box's centre
    nearest = min(seps, key=seps.get)
    assert nearest == "near"
    assert f.says == f"keep 1.5 m from everyone (near is {seps['near']:.1f} m away)"
    assert sorted(w.members["clearance"]) == ["far", "mid", "near"]


def test_what_if_keeps_an_unusable_member_list(shipped):
    """A member list that is a bad reading (more than max = 1 members) stays one in S': the
    hypothetical state is not decided as if nobody were there."""
    s = dict(CONSTRUCTION_BASE, crew=[{"id": "a", "x": 5.0, "y": 5.0}, {"id": "b", "x": 6.0, "y": 6.0}])
    assert shipped.decide(s).behaviour == "stop"
    a = shipped.what_if(s, {"human.x": 5.0}, target="continue")
    assert a.decision.behaviour == "stop" and a.target_permitted is False
    assert a.state["crew"] == s["crew"]
    assert any(e.get("variable") == "crew" for e in a.decision.input_errors)
