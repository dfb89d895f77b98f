"""Issue 21: on a spec with time, why-not and counterfactual say what to change and how long
to wait when a change plus a wait reaches the behaviour (a `held_for` that no change
satisfies at this tick); they said "No change you can make fixes it"."""
from __future__ import annotations

import json

import pytest

import certexplain
from certexplain.cli import main
from conftest import ENVELOPES

ACT = ENVELOPES / "dwell_act.toml"     # full_speed: held_for(human.d >= 1.5, 0.5 s); d actionable


@pytest.fixture(scope="module")
def env():
    return certexplain.load(ACT)


def _first_full_speed(env, d: float, t0: float, memory=None) -> float:
    """By hand: run the controller from (t0, memory) with human.d = d at the fastest
    ticks dt allows and return the first time it chooses full_speed."""
    ctl = env.controller()
    if memory is not None:
        ctl._mem = env.memory_tuple(memory)
    t = t0
    for _ in range(100):
        if ctl.step({"human.d": d, "t": t}).behaviour == "full_speed":
            return t
        t = round(t + 0.05, 10)
    raise AssertionError("never")


def test_why_not_single_state_says_change_and_wait(env):
    w = env.why_not({"human.d": 1.0}, "full_speed")
    assert w.permitted is False and [list(c) for c in w.blocking_cores] == [["settled"]]
    assert "No change you can make fixes it" not in w.text
    assert w.changes == {"human.d": {"from": 1.0, "to": 1.5}}
    assert w.wait == pytest.approx(0.5) and w.resume_at == pytest.approx(0.5)
    assert "change human.d from 1.0 to 1.5" in w.text and "wait 0.5 s" in w.text
    j = w.to_json()
    assert j["changes"] == {"human.d": {"from": 1.0, "to": 1.5}} and j["wait"] == pytest.approx(0.5)
    # the controller itself: held_for needs 0.5 s of d >= 1.5 from t = 0
    assert _first_full_speed(env, 1.5, 0.0) == pytest.approx(0.5)
    assert _first_full_speed(env, 1.0 + 0.5, 0.0) <= w.resume_at + 1e-9


def test_counterfactual_single_state_change_and_wait(env):
    a = env.counterfactual({"human.d": 1.0}, "full_speed")
    assert a.status == "optimal"
    assert a.changes == {"human.d": {"from": 1.0, "to": 1.5}}
    assert a.cost == pytest.approx(0.5, abs=1e-4)
    assert a.wait == pytest.approx(0.5) and a.resume_at == pytest.approx(0.5)
    assert "wait 0.5 s" in a.text
    assert a.to_json()["wait"] == pytest.approx(0.5)


def test_mid_run_tick_with_memory(env):
    """Clear (2 m) from t = 0, then the worker reads 1.0 m at t = 0.3. Had this tick read
    1.5 m, the run that began at t = 0 would go on: full speed at t = 0.5, a wait of 0.2 s."""
    ctl = env.controller()
    for t in (0.0, 0.1, 0.2):
        ctl.step({"human.d": 2.0, "t": t})
    memory = ctl.memory
    s = {"human.d": 1.0, "t": 0.3, "memory": memory}
    w = env.why_not(s, "full_speed")
    assert w.changes == {"human.d": {"from": 1.0, "to": 1.5}}
    assert w.resume_at == pytest.approx(0.5) and w.wait == pytest.approx(0.2)
    assert _first_full_speed(env, 1.5, 0.3, memory) == pytest.approx(0.5)
    a = env.counterfactual(s, "full_speed")
    assert a.changes == w.changes and a.resume_at == pytest.approx(0.5)


def test_cli_why_not_and_counterfactual(env, tmp_path, capsys):
    st = tmp_path / "s.json"
    st.write_text(json.dumps({"human.d": 1.0}))
    assert main(["why-not", str(ACT), "--state", str(st), "--behaviour", "full_speed", "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["wait"] == pytest.approx(0.5) and j["changes"]["human.d"]["to"] == 1.5
    assert main(["counterfactual", str(ACT), "--state", str(st), "--target", "full_speed"]) == 0
    out = capsys.readouterr().out
    assert "change human.d from 1.0 to 1.5" in out and "wait 0.5 s" in out


def test_no_actionable_variable_no_change_claimed():
    """dwell.toml reads nothing actionable: no change is invented, and the wait stays the
    wait of the readings as they are."""
    env = certexplain.load(ENVELOPES / "dwell.toml")
    s = {"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 3.0}
    w = env.why_not(s, "full_speed")
    assert w.changes == {}
    a = env.counterfactual(s, "full_speed")
    assert not a.changes
