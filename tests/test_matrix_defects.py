"""The feature x command matrix: defects of issue 21 met on the matrix families, each against
what the docs and the hand-written reference controller (tests/matrix/reference.py) say."""
from __future__ import annotations

import pytest

from matrix import reference as R
from matrix.harness import cli, envelope, write_state

SITE = {"human.x": 4.0, "human.y": 0.0, "human.zone": "aisle", "robot.x": 0.0, "robot.y": 0.0,
        "env.visibility": 0.9, "env.door_closed": True}


@pytest.mark.parametrize("name", ["collections", "all"])
def test_json_margins_tell_plus_from_minus_infinity(name, tmp_path):
    f = R.FAMILY[name]
    empty, bad = dict(SITE, crew=[]), dict(SITE, crew="nobody")
    assert R.decide(f, empty).status["crew_clear"] == "holds" and R.decide(f, bad).status["crew_clear"] == "bad"
    _, a, _ = cli("decide", f.spec, "--state", write_state(tmp_path / "a.json", empty), "--json")
    _, b, _ = cli("decide", f.spec, "--state", write_state(tmp_path / "b.json", bad), "--json")
    assert a["constraints"]["crew_clear"]["holds"] and not b["constraints"]["crew_clear"]["holds"]
    assert a["constraints"]["crew_clear"]["margin"] != b["constraints"]["crew_clear"]["margin"]


@pytest.mark.parametrize("name", ["time", "all"])
def test_a_change_and_a_wait(name):
    """The worker 1 m away in the cell with the door open: stepping back and closing the door,
    then waiting P.t_settle with the readings as they are, permits continue (the reference's run)."""
    f = R.FAMILY[name]
    s = dict(SITE, **{"human.x": 1.0, "human.zone": "cell", "env.door_closed": False, "t": 0.0})
    fixed = dict(s, **{"human.x": 3.0, "env.door_closed": True})
    run = [dict(fixed, t=k * 0.25) for k in range(3)]
    assert [d.behaviour for d in R.run(f, run)] == ["slow", "slow", "continue"]
    env = envelope(name)
    wn = env.why_not(s, "continue").to_json()
    cf = env.counterfactual(s, "continue").to_json()
    # at this tick settled blocks (fixable is false: a blocking core, docs/explain.md); the
    # answer is a change plus a wait
    assert wn["changes"] and wn["wait"] == 0.5, wn["text"]
    assert cf["status"] in ("optimal", "feasible"), cf["text"]
    assert cf["wait"] == 0.5 and R.permits(f, cf["state"], "slow")


def test_a_wait_alone():
    """With nothing to change, why-not and counterfactual say how long to wait (docs/time.md)."""
    f = R.FAMILY["time"]
    s = dict(SITE, t=0.0)
    run = [dict(s, t=k * 0.25) for k in range(3)]
    assert [d.behaviour for d in R.run(f, run)] == ["slow", "slow", "continue"]
    env = envelope("time")
    assert (env.why_not(s, "continue").to_json()["wait"], env.counterfactual(s, "continue").to_json()["wait"]) == (0.5, 0.5)
