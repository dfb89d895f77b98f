"""Time (docs/time.md): the controller with memory against a reference that re-reads the
whole history at every tick (no memory cells, no generated code), its fail-safe, and the
memoryless envelopes it must leave exactly as they were."""
from __future__ import annotations

import math
import random

import pytest

import certexplain
from certexplain import StateError

from conftest import CONSTRUCTION_BASE, ENVELOPES, SPECS

DWELL = ENVELOPES / "dwell.toml"
CONF_MIN, SETTLE, CLEAR, JERK = 0.6, 0.5, 1.0, 2.0


@pytest.fixture(scope="module")
def dwell():
    return certexplain.load(DWELL)


def reference(history: list[dict]) -> list[str]:
    """Decisions of tests/envelopes/dwell.toml, each recomputed from the whole history."""
    out = []
    for n, s in enumerate(history):
        t = s["t"]
        seen = s["env.camera_conf"] >= CONF_MIN
        start = n
        while start > 0 and history[start - 1]["env.camera_conf"] >= CONF_MIN:
            start -= 1
        settled = seen and t - history[start]["t"] >= SETTLE
        cleared = not any(h["env.obstacle"] and t - h["t"] <= CLEAR for h in history[:n + 1])
        if n == 0:
            steady = False
        else:
            r = (s["robot.load"] - history[n - 1]["robot.load"]) / (t - history[n - 1]["t"])
            steady = -JERK <= r <= JERK
        not_from_stop = (out[-1] if out else "protective_stop") != "protective_stop"
        if seen and settled and cleared and steady and not_from_stop:
            out.append("full_speed")
        elif seen:
            out.append("reduced")
        else:
            out.append("protective_stop")
    return out


def random_run(rng: random.Random, n: int, lo=0.05, hi=0.25) -> list[dict]:
    t, conf, load, out = rng.uniform(0, 5), 0.7, 5.0, []
    for _ in range(n):
        conf = min(1.0, max(0.0, conf + rng.choice([-0.15, -0.05, 0.0, 0.05, 0.1])))
        load = min(20.0, max(0.0, load + rng.choice([0.0, 0.0, 0.1, -0.1, 0.6])))
        out.append({"env.camera_conf": conf, "env.obstacle": rng.random() < 0.04,
                    "robot.load": load, "t": t})
        t += rng.choice([lo, hi, rng.uniform(lo, hi)])
    return out


def test_a_spec_with_time_gets_a_controller_with_memory(dwell):
    assert type(dwell).__name__ == "TemporalEnvelope"
    kinds = sorted(op.kind for op in dwell.temporal.operators)
    assert kinds == ["held_for", "rate", "within"]
    assert "previous_decision" in dwell.controller().memory


@pytest.mark.parametrize("seed", range(6))
def test_controller_agrees_with_the_whole_history_reference(dwell, seed):
    run = random_run(random.Random(seed), 300)
    ctl = dwell.controller()
    got = [ctl.step(s).behaviour for s in run]
    assert got == reference(run)
    assert {"full_speed", "reduced", "protective_stop"} <= set(got)


def test_held_for_boundary_is_inclusive_and_starts_false(dwell):
    ctl = dwell.controller()
    ticks = [0.0, 0.25, 0.5, 0.75]
    got = [ctl.step({"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 1.0, "t": t})
           for t in ticks]
    assert [d.behaviour for d in got] == ["reduced", "reduced", "full_speed", "full_speed"]
    assert "settled" in got[1].active and "settled" not in got[2].active


def test_memory_is_constant_size(dwell):
    ctl = dwell.controller()
    size = len(ctl.memory)
    for s in random_run(random.Random(1), 500):
        ctl.step(s)
    assert len(ctl.memory) == size == len(ctl._mem)


@pytest.mark.parametrize("bad_t", [None, "soon", math.nan, math.inf, 1.0, 0.9])
def test_a_time_that_does_not_increase_is_a_bad_reading(dwell, bad_t):
    ctl = dwell.controller()
    for t in (0.0, 0.25, 0.5, 0.75, 1.0):
        d = ctl.step({"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 1.0, "t": t})
    assert d.behaviour == "full_speed"
    s = {"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 1.0}
    if bad_t is not None:
        s["t"] = bad_t
    d = ctl.step(s)
    assert d.behaviour == "reduced"
    assert {"settled", "cleared", "steady_load"} <= set(d.active)
    assert [e["variable"] for e in d.to_json()["input_errors"]] == ["t"]


def test_a_gap_longer_than_dt_is_a_bad_reading(dwell):
    ctl = dwell.controller()
    for t in (0.0, 0.25, 0.5, 0.75):
        ctl.step({"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 1.0, "t": t})
    d = ctl.step({"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 1.0, "t": 2.0})
    assert d.behaviour == "reduced"
    assert "more than dt" in d.to_json()["input_errors"][0]["problem"]


def test_nan_breaks_held_for_where_an_stl_monitor_reports_it_satisfied(dwell):
    """A NaN confidence stops the robot and restarts the settling time."""
    ctl = dwell.controller()
    t, out = 0.0, []
    for conf in [0.9] * 4 + [math.nan] + [0.9] * 4:
        out.append(ctl.step({"env.camera_conf": conf, "env.obstacle": False,
                             "robot.load": 1.0, "t": t}).behaviour)
        t += 0.25
    # held again from t = 1.25 (the NaN at t = 1.0 breaks the run): full speed from 1.75
    assert out == ["reduced", "reduced", "full_speed", "full_speed", "protective_stop",
                   "reduced", "reduced", "full_speed", "full_speed"]


def test_a_missing_obstacle_reading_counts_as_seen_for_the_window(dwell):
    ctl = dwell.controller()
    t, out = 0.0, []
    for obst in [False] * 4 + [None] + [False] * 6:
        s = {"env.camera_conf": 0.9, "robot.load": 1.0, "t": t}
        if obst is not None:
            s["env.obstacle"] = obst
        out.append(ctl.step(s).behaviour)
        t += 0.25
    # unknown at t = 1.0: not within(obstacle, 1 s) cannot be known until t > 2.0
    assert out[4:] == ["reduced", "reduced", "reduced", "reduced", "reduced", "full_speed", "full_speed"]


def test_step_refuses_a_memory_from_outside(dwell):
    with pytest.raises(StateError):
        dwell.controller().step({"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 1.0,
                                 "t": 0.0, "memory": {}})


@pytest.mark.parametrize("name", ["palletizing.toml", "paper_table2.toml", "ssm_iso15066.toml"])
def test_a_spec_without_time_is_unchanged(name):
    env = certexplain.load(SPECS / name)
    assert type(env).__name__ == "Envelope"
    ctl = env.controller()
    from certexplain.testing import states
    from hypothesis import given, settings, HealthCheck

    @settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
    @given(states(env))
    def run(s):
        d = ctl.step({**s, "t": 1.0})
        e = env.decide(s)
        assert (d.behaviour, d.active, d.binding) == (e.behaviour, e.active, e.binding)
        assert d.margins == e.margins or all(
            (a == b) or (math.isnan(a) and math.isnan(b)) for a, b in zip(d.margins.values(), e.margins.values()))

    run()


def test_decide_on_one_state_assumes_nothing_has_held_yet(dwell, construction):
    d = dwell.decide({"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 1.0, "t": 3.0})
    assert d.behaviour == "reduced" and "settled" in d.active
    # construction: `not within(occluded, t_settle)` holds with no history of an occlusion
    assert construction.decide(dict(CONSTRUCTION_BASE)).behaviour == "continue"


def test_resume_at_is_the_first_tick_the_candidate_is_chosen(dwell):
    ctl = dwell.controller()
    t = 0.0
    for obst in [False, False, True, False, False]:
        ctl.step({"env.camera_conf": 0.9, "env.obstacle": obst, "robot.load": 1.0, "t": t})
        t += 0.2
    last = ctl.last.state["t"]
    r = ctl.resume_at()
    assert r == pytest.approx(0.4 + CLEAR) and r > 0.4 + CLEAR - 1e-12
    s = {"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 1.0}
    # replay with the readings held: not at any tick before r, and at r itself
    for probe in (math.nextafter(r, 0.0), r):
        c = dwell.controller()
        tt = 0.0
        for obst in [False, False, True, False, False]:
            c.step({**s, "env.obstacle": obst, "t": tt})
            tt += 0.2
        x = last
        while x + 0.25 < probe:
            x += 0.2
            c.step({**s, "t": x})
        d = c.step({**s, "t": probe})
        assert (d.behaviour == "full_speed") == (probe == r)
    a = ctl.why()
    assert a.resume_at == r and "resume" in a.text
    wn = ctl.why_not("full_speed")
    assert wn.wait == pytest.approx(r - last) and wn.resume_at == r


def test_resume_at_is_none_when_waiting_cannot_help(dwell):
    ctl = dwell.controller()
    for t in (0.0, 0.2):
        ctl.step({"env.camera_conf": 0.3, "env.obstacle": False, "robot.load": 1.0, "t": t})
    assert ctl.last.behaviour == "protective_stop"
    assert ctl.resume_at("full_speed") is None


def test_counterfactual_answers_wait(dwell):
    ctl = dwell.controller()
    t = 0.0
    for obst in [False, True, False]:
        ctl.step({"env.camera_conf": 0.9, "env.obstacle": obst, "robot.load": 1.0, "t": t})
        t += 0.2
    cf = ctl.counterfactual("full_speed")
    assert cf.wait == pytest.approx(0.2 + CLEAR - 0.4)
    assert "wait" in cf.text.lower()
