"""Time and uncertainty together (docs/uncertainty.md, "Over time"): the controller with
memory over boxes of readings. Checked against the whole-history reference of
tests/test_time.py run on point sequences drawn inside the boxes: at every tick the robust
controller is never earlier in the chain than the exact controller on any of them."""
from __future__ import annotations

import random

import pytest

import certexplain

from conftest import ENVELOPES, SPECS
from test_time import random_run, reference

PM = 0.03                                       # camera_conf plus or minus
CHAIN = ["full_speed", "reduced", "protective_stop"]


@pytest.fixture(scope="module")
def noisy_dwell(tmp_path_factory):
    text = (ENVELOPES / "dwell.toml").read_text()
    text = text.replace('camera_conf = { type = "real", range = [0, 1] }',
                        f'camera_conf = {{ type = "real", range = [0, 1], uncertainty = {PM} }}')
    assert f"uncertainty = {PM}" in text
    p = tmp_path_factory.mktemp("noisy") / "dwell.toml"
    p.write_text(text)
    return certexplain.load(p)


def _inside(rng: random.Random, run: list[dict]) -> list[dict]:
    """One point sequence inside the boxes of a run (often at a box's end)."""
    out = []
    for s in run:
        c = s["env.camera_conf"]
        x = rng.choice([c - PM, c + PM, rng.uniform(c - PM, c + PM)])
        out.append({**s, "env.camera_conf": min(1.0, max(0.0, x))})
    return out


def test_never_earlier_than_the_exact_controller_on_any_sequence_in_the_boxes(noisy_dwell):
    later, reached = 0, set()
    for seed in range(4):
        rng = random.Random(seed)
        run = random_run(rng, 200)
        ctl = noisy_dwell.controller()
        robust = [ctl.step(s) for s in run]
        assert all(d.robust for d in robust)
        reached |= {d.behaviour for d in robust}
        for _ in range(25):
            exact = reference(_inside(rng, run))
            for d, e in zip(robust, exact):
                assert CHAIN.index(d.behaviour) >= CHAIN.index(e), (seed, d.state)
                later += CHAIN.index(d.behaviour) > CHAIN.index(e)
    assert later > 0                             # the boxes made it more cautious somewhere
    assert reached == set(CHAIN)                 # and it still reaches every behaviour


def test_an_uncertain_tick_leaves_held_for_unknown_until_its_window_passes(noisy_dwell):
    """conf 0.61 +- 0.03 may be below 0.6: the settling clock cannot have started there, and
    `settled` is unknown (violated) for the whole settle time after it, not just one tick."""
    ctl = noisy_dwell.controller()
    base = {"env.obstacle": False, "robot.load": 5.0}
    confs = [0.9] * 8 + [0.61] + [0.9] * 8
    got = []
    for k, c in enumerate(confs):
        d = ctl.step({**base, "env.camera_conf": c, "t": 0.1 * k})
        got.append((d.behaviour, d.status["settled"] if d.robust else None))
    assert got[7][0] == "full_speed"
    assert got[8] == ("protective_stop", "uncertain")          # seen is uncertain too
    # had 0.61 been >= 0.6, the clock would still run: settled is uncertain, not violated,
    # until the 0.5 s settle time has passed since the tick after it
    assert got[9:14] == [("reduced", "uncertain")] * 5
    assert got[14:] == [("full_speed", "holds")] * 3
    exact = reference([{**base, "env.camera_conf": c, "t": 0.1 * k} for k, c in enumerate(confs)])
    assert exact[8:10] == ["full_speed"] * 2      # at the centre it would not have slowed


def test_not_within_is_fail_safe_over_an_uncertain_condition(tmp_path):
    """`not within(C, T)` read over a box: a tick where C is uncertain might have been one
    where C held, so the constraint is violated until T has passed (never permitted early)."""
    text = (ENVELOPES / "dwell.toml").read_text()
    text = text.replace('[constraints.cleared]\nholds = "not within(env.obstacle, P.clear)"',
                        '[constraints.cleared]\nholds = "not within(env.camera_conf < 0.3, P.clear)"')
    text = text.replace('camera_conf = { type = "real", range = [0, 1] }',
                        f'camera_conf = {{ type = "real", range = [0, 1], uncertainty = {PM} }}')
    p = tmp_path / "w.toml"
    p.write_text(text)
    env = certexplain.load(p)
    ctl = env.controller()
    base = {"env.obstacle": False, "robot.load": 5.0}
    seq = [0.9] * 8 + [0.31] + [0.9] * 14          # 0.31 +- 0.03: maybe below 0.3
    out = [ctl.step({**base, "env.camera_conf": c, "t": 0.1 * k}) for k, c in enumerate(seq)]
    assert out[7].behaviour == "full_speed"
    assert out[8].behaviour == "protective_stop"                      # seen is violated
    # the 1.0 s window after t = 0.8: cleared is uncertain (0.31 may have been below 0.3)
    assert [(d.behaviour, d.status["cleared"]) for d in out[9:19]] == [("reduced", "uncertain")] * 10
    assert [d.behaviour for d in out[19:]] == ["full_speed"] * 4


def test_a_rate_of_a_box_is_unknown_and_a_rate_of_points_as_before(noisy_dwell):
    ctl = noisy_dwell.controller()
    exact = certexplain.load(ENVELOPES / "dwell.toml").controller()
    for k in range(10):
        s = {"env.obstacle": False, "robot.load": 5.0, "env.camera_conf": 0.9, "t": 0.1 * k}
        d, e = ctl.step(s), exact.step(s)
        assert d.margins["steady_load"] == e.margins["steady_load"]
    assert d.behaviour == e.behaviour == "full_speed"
    s = {"env.obstacle": False, "env.camera_conf": 0.9}
    # a box against the last (exact) sample: the slope over the box, [-1, 1] kg/s here
    d = ctl.step({**s, "robot.load": {"lo": 4.9, "hi": 5.1}, "t": 1.0})
    assert d.behaviour == "full_speed" and d.status["steady_load"] == "holds"
    # ... but a box is no sample for the next tick: its rate is unknown (fail-safe)
    d = ctl.step({**s, "robot.load": 5.0, "t": 1.1})
    assert d.behaviour == "reduced" and d.margins["steady_load"] == float("-inf")
    d = ctl.step({**s, "robot.load": 5.0, "t": 1.2})            # two exact samples again
    assert d.status["steady_load"] == "holds"
    d = ctl.step({**s, "robot.load": {"lo": 4.0, "hi": 5.1}, "t": 1.3})      # -10 .. 1 kg/s
    assert d.status["steady_load"] == "uncertain" and d.behaviour == "reduced"


def test_decide_why_and_a_trace_record_agree_with_the_controller(noisy_dwell):
    ctl = noisy_dwell.controller()
    base = {"env.obstacle": False, "robot.load": 5.0}
    for k, c in enumerate([0.9] * 6 + [0.61, 0.9]):
        d = ctl.step({**base, "env.camera_conf": c, "t": 0.1 * k})
        record = {**d.state, "memory": d.memory}
        again = noisy_dwell.decide(record)
        assert again.behaviour == d.behaviour and again.margins == d.margins
        assert again.highs == d.highs
    w = ctl.why()
    assert w.behaviour == "full_speed" or "uncertain" in w.text or "could be" in w.text
    first = noisy_dwell.decide({**base, "env.camera_conf": 0.9})
    assert first.robust and first.behaviour == "reduced"       # nothing has held yet


def test_the_construction_site_with_uncertainty_decides_robustly_every_tick():
    """The shipped construction envelope (its settling time, the worker's position to within
    0.1 m): 1.55 m away may be 1.45 m, at every tick of the controller."""
    env = certexplain.load(SPECS / "construction.toml")
    assert env.spec.variables["human.x"].uncertainty == 0.1
    ctl = env.controller()
    s = {"human.x": 1.55, "human.y": 0.0, "robot.x": 0.0, "robot.y": 0.0, "human.side": "front",
         "human.guiding": False, "robot.speed": 0.2, "robot.load": 0.0, "env.visibility": 0.9,
         "env.occluder": "none", "env.occluder_zone": "none", "env.occluder_near": "none"}
    for k in range(3):
        d = ctl.step({**s, "t": 0.5 * k})
        assert d.robust and d.status["proximity"] == "uncertain" and d.behaviour == "stop"
    d = ctl.step({**s, "human.x": 1.7, "t": 1.5})
    assert d.status["proximity"] == "holds" and d.behaviour == "continue"


def test_the_robust_tick_needs_only_the_times_validity_of_the_exact_step():
    """boxed_tick (the time's validity alone, compile_okt) gives what the exact step then
    the box evaluator gave: margins, bounds, bad readings (t among them) and next memory,
    on hostile runs of the shipped construction envelope (bad times included)."""
    import random
    env = certexplain.load(SPECS / "construction.toml")
    rng = random.Random(5)
    base = {"human.x": 3.0, "human.y": 0.5, "robot.x": 0.0, "robot.y": 0.0, "human.side": "right",
            "human.guiding": False, "robot.speed": 0.2, "robot.load": 10.0, "env.visibility": 0.7,
            "env.occluder": "none", "env.occluder_zone": "none", "env.occluder_near": "none"}
    ctl = env.controller()
    t, bad_t = 0.0, 0
    for k in range(400):
        t += rng.choice([0.05, 0.2, 0.5, 0.01, 2.0])
        s = {**base, "human.x": rng.uniform(0.5, 3), "env.visibility": rng.choice([0.59, 0.61, 0.7, float("nan")]),
             "t": rng.choice([t, t, t, float("nan"), t - 5.0, "soon"])}
        if rng.random() < 0.3:
            s["crew"] = [{"x": rng.uniform(-2, 2), "y": 0.0}]
        run, _ = env.split(s)
        memory = ctl._mem
        m, bad, okt, nxt = env._step(run, memory)
        old = env.boxed(run, memory, okt, bad) + (okt,)
        assert env.boxed_tick(run, memory) == old, s
        bad_t += not okt
        ctl.step(s)
    assert bad_t > 50
