"""held_for / within over boxes: an interval reading is judged over its box, tick after tick.

The robust tick's windows once computed a guard's condition on the raw reading (a box read as
a point: a TypeError for an interval, fail-safe for ever; the point value for a number), so an
interval reading inside `held_for` / `within` never let the robot continue. The oracle here is
the point controller run on sequences of points drawn inside the boxes: whatever the robust
controller permits at a tick, every such run permits too (never more permissive), and a box
reading equal to the declared uncertainty decides as the number does."""
from __future__ import annotations

import json
import random
import subprocess
import sys

import pytest

import certexplain
from conftest import CONSTRUCTION_BASE, ENVELOPES, SHIPPED_CONSTRUCTION

WINDOWS = ENVELOPES / "boxed_windows.toml"


@pytest.fixture(scope="module")
def env():
    return certexplain.load(WINDOWS)


def test_a_box_as_wide_as_the_declared_one_decides_as_the_number(tmp_path):
    state = {**CONSTRUCTION_BASE, "env.visibility": {"value": 0.8, "pm": 0.02}}
    f = tmp_path / "s.json"
    f.write_text(json.dumps(state))
    out = subprocess.run([sys.executable, "-m", "certexplain", "decide", str(SHIPPED_CONSTRUCTION),
                          "--state", str(f), "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["behaviour"] == "continue"
    shipped = certexplain.load(SHIPPED_CONSTRUCTION)
    plain = shipped.decide({**CONSTRUCTION_BASE, "env.visibility": 0.8})
    boxed = shipped.decide(state)
    assert boxed.behaviour == plain.behaviour == "continue"
    assert boxed.values == plain.values


def test_an_interval_reading_inside_a_window_lets_the_controller_continue():
    shipped = certexplain.load(SHIPPED_CONSTRUCTION)
    ctl = shipped.controller()
    seen = []
    for k in range(40):
        d = ctl.step({**CONSTRUCTION_BASE, "env.visibility": {"lo": 0.78, "hi": 0.82}, "t": 0.1 * k})
        seen.append(d.behaviour)
        assert not d.input_errors, d.input_errors
    assert set(seen) == {"continue"}


def _permitted(env, d) -> set[str]:
    m = dict(zip(d.ids, d.values))
    return {b for b, beh in env.spec.behaviours.items() if all(m[c] >= 0 for c in beh.requires)}


def _run(rng: random.Random, n: int) -> list[dict]:
    """Boxed readings around the thresholds, and a time gap now and then too large."""
    t, out = 0.0, []
    for _ in range(n):
        t += rng.choice([0.1, 0.1, 0.1, 0.2, 0.45])
        v = rng.choice([0.55, 0.59, 0.6, 0.61, 0.63, 0.7, 0.9])
        w = rng.choice([0.0, 0.005, 0.02, 0.04])
        d = rng.choice([0.8, 0.95, 1.0, 1.05, 1.2, 3.0])
        out.append({"env.v": {"lo": max(0.0, v - w), "hi": min(1.0, v + w)},
                    "human.d": {"lo": max(0.0, d - 0.05), "hi": d + 0.05}, "t": t})
    return out


def _points(rng: random.Random, run: list[dict]) -> list[dict]:
    """One run of exact readings, each inside its tick's box (corners, middle or anywhere)."""
    out = []
    for s in run:
        p = {"t": s["t"]}
        for k in ("env.v", "human.d"):
            lo, hi = s[k]["lo"], s[k]["hi"]
            p[k] = rng.choice([lo, hi, (lo + hi) / 2, rng.uniform(lo, hi)])
        out.append(p)
    return out


@pytest.mark.parametrize("seed", range(12))
def test_the_robust_tick_is_never_more_permissive_than_a_run_of_points(env, seed):
    """The point runs read exact readings (interval readings of zero width: no declared box)."""
    rng = random.Random(seed)
    run = _run(rng, 30)
    robust = env.controller()
    rob = [_permitted(env, robust.step(s)) for s in run]
    exact = certexplain.load(WINDOWS)
    for _ in range(10):
        ctl = exact.controller()
        for k, p in enumerate(_points(rng, run)):
            point = {key: ({"lo": v, "hi": v} if key != "t" else v) for key, v in p.items()}
            have = _permitted(exact, ctl.step(point))
            assert rob[k] <= have, (seed, k, run[k], p, rob[k], have)


def test_the_robust_tick_still_allows_what_every_point_allows(env):
    """Availability: a run whose boxes lie well inside every threshold goes, after the hold."""
    ctl = env.controller()
    got = [ctl.step({"env.v": {"lo": 0.8, "hi": 0.85}, "human.d": {"lo": 2.0, "hi": 2.2},
                     "t": 0.1 * k}).behaviour for k in range(10)]
    assert got[:3] == ["slow"] * 3 and set(got[4:]) == {"go"}, got
