"""The feature x command matrix (issue 21, item 3): every command on each spec family of
tests/matrix/ (plain, collections, time, uncertainty, all three together), each answer checked
against the family's hand-written reference controller (tests/matrix/reference.py), which
imports nothing of certexplain. Combinations that fail today are strict xfails naming the defect."""
from __future__ import annotations

import pytest

from matrix import gen
from matrix import reference as R
from matrix.harness import batchable, cli, columns, envelope, write_state

FAMILIES = R.FAMILIES
TIMELESS = ("plain", "collections", "uncertainty")


def fam(name: str) -> R.Family:
    return R.FAMILY[name]


def same_decision(d, r: R.RefDecision, where) -> None:
    assert d.behaviour == r.behaviour, (where, d.behaviour, r.behaviour, r.status)
    assert d.candidate == r.candidate, where
    assert list(d.active) == r.active, (where, d.active, r.active)
    assert list(d.binding) == r.binding, (where, d.binding, r.binding)
    for c, st in r.status.items():
        assert (d.status[c] == "holds") == (st == "holds"), (where, c, d.status[c], st)
        if st in ("holds", "violated", "uncertain"):
            assert d.status[c] == st, (where, c, d.status[c], st)


# ---------------------------------------------------------------- decide

def _decide_states(name: str, boxes: bool, seed: int = 11, n: int = 150) -> None:
    env = envelope(name)
    for i, s in enumerate(gen.states(fam(name), seed, n, boxes=boxes)):
        for request in (None, "slow"):
            same_decision(env.decide(s, request=request), R.decide(fam(name), s, request), (i, s, request))


@pytest.mark.parametrize("name", FAMILIES)
def test_decide_python(name):
    _decide_states(name, boxes=name != "all")


def test_decide_python_interval_readings_with_time():
    _decide_states("all", boxes=True)


@pytest.mark.parametrize("name", FAMILIES)
def test_decide_cli(name, tmp_path):
    for i, s in enumerate(gen.states(fam(name), 12, 4)):
        _, out, _ = cli("decide", fam(name).spec, "--state", write_state(tmp_path / "s.json", s), "--json",
                        process=i == 0)
        r = R.decide(fam(name), s)
        assert (out["behaviour"], out["candidate"], out["active"], out["binding"]) == \
            (r.behaviour, r.candidate, r.active, r.binding), (i, s)
        for c, st in r.status.items():
            assert out["constraints"][c]["holds"] == (st == "holds"), (i, c)


def _batch(name: str, seed: int = 13, n: int = 400) -> None:
    f = fam(name)
    states = [s for s in gen.states(f, seed, n, boxes=False) if batchable(f, s)]
    b = envelope(name).decide_batch(columns(f, states))
    for i, s in enumerate(states):
        r = R.decide(f, s)
        assert b.behaviour[i] == r.behaviour, (i, s, b.behaviour[i], r.behaviour, r.status)


@pytest.mark.parametrize("name", FAMILIES)
def test_decide_batch(name):
    _batch(name)


@pytest.mark.parametrize("name", ["uncertainty", "all"])
def test_decide_batch_interval_columns(name):
    f = fam(name)
    states = [s for s in gen.states(f, 14, 400, boxes=True) if batchable(f, s)]
    for s in states:
        for k in ("human.x", "env.visibility"):
            v = s.get(k)
            if isinstance(v, dict) and "value" in v:
                s[k] = {"lo": v["value"] - v["pm"], "hi": v["value"] + v["pm"]}
    states = [s for s in states if not R.delicate(f, s)]
    b = envelope(name).decide_batch(columns(f, states))
    for i, s in enumerate(states):
        r = R.decide(f, s)
        assert b.behaviour[i] == r.behaviour, (i, s, b.behaviour[i], r.behaviour, r.status)


@pytest.mark.parametrize("name", ["uncertainty", "all"])
def test_decide_batch_bad_interval_rows(name):
    """Unusable boxes ({lo, hi} with an infinite or NaN end, or lo > hi) decide their own row
    fail-safe, and no row changes its neighbour's decision (issue 21)."""
    import math

    import numpy as np
    f = fam(name)
    base = {"human.x": 3.0, "human.y": 0.0, "human.zone": "aisle", "robot.x": 0.0, "robot.y": 0.0,
            "env.visibility": 0.9, "env.door_closed": True}
    if f.members:
        base["crew"] = [{"x": 5.0, "y": 0.0, "role": "picker"}]
    good = {"human.x": (2.9, 3.1), "env.visibility": (0.88, 0.92)}
    for var, (lo, hi) in good.items():
        for bad in ((lo, -math.inf), (-math.inf, -math.inf), (math.inf, math.inf), (math.nan, math.nan), (hi, lo)):
            rows = [dict(base, **{var: {"lo": b[0], "hi": b[1]}}) for b in (bad, (lo, hi), bad)]
            cols = columns(f, rows)
            cols[var] = {"lo": np.array([r[var]["lo"] for r in rows]), "hi": np.array([r[var]["hi"] for r in rows])}
            got = list(envelope(name).decide_batch(cols).behaviour)
            assert got == [R.decide(f, r).behaviour for r in rows], (var, bad, got)
            assert got[1] == envelope(name).decide(rows[1]).behaviour


# ---------------------------------------------------------------- step

def _step_runs(name: str, boxes: bool, seeds=range(8), bad_time: float = 0.0, ticks: int = 36) -> None:
    f = fam(name)
    for seed in seeds:
        states = gen.run(f, seed, ticks, boxes=boxes, bad_time=bad_time)
        ctl = envelope(name).controller()
        for i, (s, r) in enumerate(zip(states, R.run(f, states))):
            same_decision(ctl.step(s), r, (seed, i, s))


@pytest.mark.parametrize("name", FAMILIES)
def test_step(name):
    _step_runs(name, boxes=False)


@pytest.mark.parametrize("name", ["time", "all"])
def test_step_bad_times(name):
    """NaN, missing and repeated t, intervals outside [time] dt: what reads memory is violated
    at that tick, a held_for run starts again, a within counts the tick as a possible C."""
    _step_runs(name, boxes=False, seeds=range(100, 108), bad_time=0.15)


@pytest.mark.parametrize("name", ["uncertainty"])
def test_step_interval_readings(name):
    _step_runs(name, boxes=True)


def test_step_interval_readings_with_time():
    _step_runs("all", boxes=True)


def test_step_held_for_over_a_sure_box():
    f = fam("all")
    base = {"human.x": 6.0, "human.y": 0.0, "human.zone": "aisle", "robot.x": 0.0, "robot.y": 0.0,
            "env.door_closed": True, "crew": []}
    states = [dict(base, t=k * 0.25, **{"env.visibility": {"lo": 0.78, "hi": 0.82}}) for k in range(12)]
    ref = R.run(f, states)
    assert [r.behaviour for r in ref][:2] == ["slow", "slow"] and ref[-1].behaviour == "continue"
    ctl = envelope("all").controller()
    assert [ctl.step(s).behaviour for s in states] == [r.behaviour for r in ref]
