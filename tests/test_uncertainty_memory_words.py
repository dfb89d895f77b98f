"""What the robot says when the doubt is in its memory: on the shipped construction spec,
after the forklift drives off, visibility passes 0.596 +- 0.02 at t = 1.6 s (it could have
been below 0.6), so the settling window counts from there; and a worst case is said in words
only for a comparison the box puts in doubt."""
from __future__ import annotations

from pathlib import Path

import certexplain
from certexplain.dialogue import load_scenario, simulate
from certexplain.explain.uncertainty import WorstCase

ROOT = Path(__file__).resolve().parent.parent


def test_the_settling_window_counts_from_the_tick_that_could_not_be_told(tmp_path):
    env = certexplain.load(ROOT / "specs" / "construction.toml")
    r = simulate(env, load_scenario(ROOT / "scenarios" / "forklift_clears.toml"), tmp_path / "t.jsonl")
    said = {t.said: t.answer for t in r.turns}
    why = said["Why are you still slow?"].text
    assert "since t = 1.6 s, when I could not be sure" in why and "1.4 s of the 2 s" in why
    assert "below the 0.6" not in why and "above the 0.6" not in why      # 0.88..0.92 is fine
    when = said["When will you go again?"].text
    assert "1.6 s of the 2 s have passed since t = 1.6 s" in when
    back = [c["t"] for c in r.changes if c["behaviour"] == "continue"]
    assert back and back[0] >= 3.6                     # not before the window from 1.6 s passed
    exact = certexplain.load(ROOT / "tests" / "envelopes" / "construction.toml")
    r2 = simulate(exact, load_scenario(ROOT / "scenarios" / "forklift_clears.toml"), tmp_path / "e.jsonl")
    why2 = {t.said: t.answer for t in r2.turns}["Why are you still slow?"].text
    assert "could not be sure" not in why2 and "1.4 s of the 2 s have passed" in why2


def test_a_worst_case_turns_the_comparison_only_from_good_to_bad():
    def w(centre, worst, low=True, threshold=1.5):
        return WorstCase("c", "separation", "m", centre, worst, worst, True, low, threshold)
    assert w(1.55, 1.45).turns                       # holds at the reading, fails at the worst
    assert not w(1.7, 1.6).turns                     # holds everywhere
    assert not w(1.2, 1.1).turns                     # fails at the reading too: not the doubt
    assert w(0.58, 0.62, low=False, threshold=0.6).turns      # an upper bound, from below
    assert not w(0.9, 0.92, low=False, threshold=0.6).turns   # an escape that fails anyway
    assert w(None, 1.45).turns and not w(None, None).turns


def _clear(**kw):
    base = {"human.x": 6.0, "human.y": 0.0, "robot.x": 0.0, "robot.y": 0.0, "human.side": "front",
            "human.guiding": False, "robot.speed": 0.2, "robot.load": 0.0, "env.visibility": 0.9,
            "env.occluder": "none", "env.occluder_zone": "none", "env.occluder_near": "none"}
    return {**base, **kw}


def test_a_doubt_outside_the_window_is_not_said():
    """A box that straddled v_min at t = 1.5 s counts while the 2 s window lasts, and not
    17 s later (the controller's memory still holds it: the words must not)."""
    from certexplain.temporal.explain import temporal_facts
    env = certexplain.load(ROOT / "specs" / "construction.toml")
    ctl = env.controller()
    ctl.step(_clear(**{"env.visibility": 0.5}, t=1.0))
    ctl.step(_clear(**{"env.visibility": 0.61}, t=1.5))       # 0.61 +- 0.02: could be below

    def window(t):
        (f,) = temporal_facts(env, env.tick(_clear(t=t), ctl._mem), ["visibility_settled"])["visibility_settled"]
        return f
    soon = window(2.0)
    assert soon["last_unsure"] == 1.5 and soon["ago"] == 0.5
    for k in range(36):
        ctl.step(_clear(t=2.0 + 0.5 * k))
    late = window(20.0)
    assert late["last_unsure"] is None and late["ago"] == 19.0            # from t = 1.0 s


def test_an_interval_time_is_a_bad_reading_not_a_crash():
    env = certexplain.load(ROOT / "specs" / "construction.toml")
    ctl = env.controller()
    ctl.step(_clear(t=0.0))
    d = ctl.step(_clear(t={"lo": 0.1, "hi": 0.2}))
    assert d.behaviour != "continue"
    assert any(e.get("variable") == "t" and "one number" in e["problem"] for e in d.input_errors)


def test_an_interval_on_an_enum_is_a_bad_reading_in_every_engine():
    """The fuzz campaign's traceback: an enum reading given as a table ({}) on the shipped
    spec (which boxes other readings) crashed the counterfactual while restating its state."""
    from certexplain.errors import CertexplainError
    env = certexplain.load(ROOT / "specs" / "construction.toml")
    s = {**_clear(), "human.side": {}, "env.occluder_zone": {"lo": 0, "hi": 1}, "forklifts": []}
    d = env.decide(s)
    assert {"human.side", "env.occluder_zone"} <= {e.get("variable") for e in d.input_errors}
    for target in env.behaviours:
        for ask in (lambda: env.counterfactual(s, target, timeout=2), lambda: env.why_not(s, target),
                    lambda: env.why(s)):
            try:
                ask().to_json()
            except CertexplainError:
                pass
