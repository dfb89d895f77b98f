"""The controller (docs/spec.md, Semantics) on the paper's construction scenario, and its fail-safe."""
from __future__ import annotations

import math

import numpy as np
import pytest

from certexplain import QueryError, StateError

from conftest import CONSTRUCTION_BASE as BASE


def decide(env, request=None, **changes):
    s = dict(BASE)
    s.update({k.replace("__", "."): v for k, v in changes.items()})
    return env.decide(s, request=request)


def test_clear_site_continues(construction):
    d = decide(construction)
    assert (d.behaviour, d.active, d.binding) == ("continue", (), ())


def test_visibility_052_slows(construction):
    """The paper: visibility 0.52 < v_min = 0.6 triggers a slowdown."""
    d = decide(construction, env__visibility=0.52, env__occluder="forklift")
    assert d.behaviour == "slow"
    assert d.binding == ("visibility",) and d.active == ("visibility",)
    assert d.margins["visibility"] == pytest.approx(0.52 - 0.6)


def test_forklift_occlusion_pauses(construction):
    d = decide(construction, env__visibility=0.35, env__occluder="forklift",
               env__occluder_zone="zone_c", env__occluder_near="column")
    assert d.behaviour == "pause"
    assert d.active == ("visibility", "visibility_slow")
    assert d.binding == ("visibility_slow",)


def test_worker_inside_safety_zone_stops(construction):
    d = decide(construction, human__x=1.2)
    assert d.behaviour == "stop" and d.binding == ("proximity",)
    assert d.margins["proximity"] == pytest.approx(1.2 - 1.5)


def test_guiding_worker_on_the_right_gets_manual_follow(construction):
    d = decide(construction, "manual_follow", human__x=0.8, human__side="right",
               human__guiding=True, robot__speed=0.0, env__visibility=0.35)
    assert d.behaviour == "manual_follow" and d.binding == ()


def test_manual_follow_refused_on_the_left_falls_back(construction):
    d = decide(construction, "manual_follow", human__x=0.8, human__side="left",
               human__guiding=True, robot__speed=0.0)
    # manual_follow -> pause (proximity violated at 0.8 m) -> stop
    assert d.behaviour == "stop"
    assert d.active == ("proximity", "guidance_zone")
    assert d.binding == ("proximity",)


@pytest.mark.parametrize("bad", [None, "a string", float("nan"), 99.0, True])
def test_bad_visibility_reading_fails_safe(construction, bad):
    s = dict(BASE)
    if bad is None:
        del s["env.visibility"]
    else:
        s["env.visibility"] = bad
    d = construction.decide(s)
    assert d.behaviour == "pause"             # every constraint reading visibility is violated
    for c in ("visibility", "visibility_slow", "guide_visible"):
        assert d.holds[c] is False and d.margins[c] == -math.inf
    assert d.holds["proximity"] is True
    [err] = d.input_errors
    assert err["variable"] == "env.visibility"
    assert set(err["constraints"]) == {"visibility", "visibility_settled", "visibility_slow", "guide_visible"}
    assert d.to_json()["constraints"]["visibility"]["margin"] == "-Infinity"


def test_bad_position_reading_stops(construction):
    s = dict(BASE, **{"human.x": "near"})
    d = construction.decide(s)
    assert d.behaviour == "stop"
    assert d.input_errors[0]["variable"] == "human.x"


def test_int_variable_rejects_a_float(cobot):
    s = {"human.gap": 2.0, "human.area": "station", "robot.load": 5.0, "robot.layer": 3.0,
         "env.tracking": 0.9}
    assert cobot.decide(s).input_errors == []          # an integral float is an integer
    d = cobot.decide(dict(s, **{"robot.layer": 2.5}))
    assert [e["variable"] for e in d.input_errors] == ["robot.layer"]


def test_nested_state_accepted_and_unknown_key_refused(construction):
    nested = {}
    for k, v in BASE.items():
        g, n = k.split(".")
        nested.setdefault(g, {})[n] = v
    assert construction.decide(nested).behaviour == "continue"
    with pytest.raises(StateError, match="'human.z' names no variable"):
        construction.decide({**BASE, "human.z": 1.0})
    with pytest.raises(StateError, match="JSON object"):
        construction.decide([1, 2])


def test_unknown_request_lists_behaviours(construction):
    with pytest.raises(QueryError, match="behaviours: continue, slow, pause, stop, manual_follow"):
        construction.decide(BASE, request="dance")


def test_division_by_zero_is_violated_not_a_crash():
    from certexplain import Envelope
    from certexplain.loader import load_text
    spec = load_text("""
[envelope]
id = "div"
version = "1"
[state.a]
x = { type = "real", range = [-1, 1] }
[constraints.ratio]
holds = "1 / a.x >= 2"
[behaviours]
go = { requires = ["ratio"], fallback = "stop" }
stop = { terminal = true }
[policy]
nominal = "go"
""", "div.toml")
    env = Envelope(spec)
    assert env.decide({"a.x": 0.25}).behaviour == "go"
    d = env.decide({"a.x": 0.0})
    assert d.behaviour == "stop"
    assert d.input_errors[0]["constraint"] == "ratio"
    b = env.decide_batch({"a.x": np.array([0.25, 0.0, -0.5])})
    assert list(b.behaviour) == ["go", "stop", "stop"]


def test_batch_fail_safe(construction):
    cols = {k: np.array([v, v, v]) for k, v in BASE.items()}
    cols["env.visibility"] = np.array([0.9, np.nan, 7.0])
    b = construction.decide_batch(cols)
    assert list(b.behaviour) == ["continue", "pause", "pause"]
    assert list(b.bad_inputs["env.visibility"]) == [False, True, True]
    del cols["human.x"]
    assert list(construction.decide_batch(cols).behaviour) == ["stop"] * 3


def _env(body: str):
    from certexplain import Envelope
    from certexplain.loader import load_text
    return Envelope(load_text("""
[envelope]
id = "edge"
version = "1"
[state.h]
x = { type = "real", range = [-1e300, 1e300] }
y = { type = "real", range = [-10, 10] }
n = { type = "int", range = [0, 10] }
""" + body + """
[behaviours]
go = { requires = ["c"], fallback = "stop" }
stop = { terminal = true }
[policy]
nominal = "go"
""", "edge.toml"))


def _both(env, state):
    single = env.decide(state).behaviour
    batch = env.decide_batch({k: np.array([v]) for k, v in state.items()}).behaviour[0]
    return single, str(batch)


def test_overflow_nan_never_lets_a_behaviour_through():
    """inf - inf is NaN; Python's min() would drop it when it is not first. Fail safe instead."""
    env = _env('[constraints.c]\nholds = "h.y >= 0 and h.x * h.x - h.x * h.x >= 1"')
    assert _both(env, {"h.x": 1e200, "h.y": 5.0, "h.n": 1}) == ("stop", "stop")
    assert env.decide({"h.x": 1e200, "h.y": 5.0, "h.n": 1}).input_errors[0]["constraint"] == "c"
    env = _env('[constraints.c]\nholds = "h.x ** 4 >= 1 or h.y > 100"')
    assert _both(env, {"h.x": 1e200, "h.y": 5.0, "h.n": 1}) == ("stop", "stop")
    assert _both(env, {"h.x": 2.0, "h.y": 5.0, "h.n": 1}) == ("go", "go")


def test_numpy_scalars_and_integral_floats_are_readings():
    env = _env('[constraints.c]\nholds = "h.n >= 3 and h.y > 0"')
    ok = {"h.x": 0.0, "h.y": np.float64(1.5), "h.n": np.int64(3)}
    assert env.decide(ok).behaviour == "go" and env.decide(ok).input_errors == []
    assert _both(env, {"h.x": 0.0, "h.y": 1.5, "h.n": 3.0}) == ("go", "go")   # 3.0 is the integer 3
    d = env.decide({"h.x": 0.0, "h.y": 1.5, "h.n": 3.5})
    assert d.behaviour == "stop" and "expected an integer" in d.input_errors[0]["problem"]
    assert _both(env, {"h.x": 0.0, "h.y": 1.5, "h.n": 3.5}) == ("stop", "stop")


def test_mixed_object_column_blocks_only_its_bad_rows(construction):
    cols = {k: np.array([v, v, v], dtype=object) for k, v in BASE.items()}
    cols["env.visibility"] = np.array([0.9, None, 0.52], dtype=object)
    assert list(construction.decide_batch(cols).behaviour) == ["continue", "pause", "slow"]
