"""Foundation benchmarks, measured side by side in one run (issue 2).

1. `Envelope.decide` vs a hand-written Python function of the construction envelope
   (same validation, margins and fallback chain);  target: within 3x.
2. `Envelope.decide_batch` on 200,000 states vs hand-written numpy;  target: within 3x.
3. Trace append throughput (TraceWriter, flush per record);  target: >= 50,000 records/s.

Run: python benchmarks/bench_foundation.py
"""
from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

import certexplain
from certexplain.trace import TraceWriter

ROOT = Path(__file__).resolve().parent.parent
ENV = certexplain.load(ROOT / "specs" / "construction.toml")
NINF = float("-inf")
SIDES = frozenset(["left", "right", "front", "back"])
OCC = frozenset(["none", "forklift", "materials"])


def hand_decide(s, request=None):
    """The construction envelope written out by hand, fail-safe included."""
    hx, hy, side, guiding = s.get("human.x"), s.get("human.y"), s.get("human.side"), s.get("human.guiding")
    rx, ry, speed, vis = s.get("robot.x"), s.get("robot.y"), s.get("robot.speed"), s.get("env.visibility")
    okpos = all((v.__class__ is float or v.__class__ is int) and -30 <= v <= 30 for v in (hx, hy, rx, ry))
    okside = side.__class__ is str and side in SIDES
    okg = guiding is True or guiding is False
    okspeed = (speed.__class__ is float or speed.__class__ is int) and 0 <= speed <= 2
    okvis = (vis.__class__ is float or vis.__class__ is int) and 0 <= vis <= 1
    sep = math.sqrt((hx - rx) ** 2 + (hy - ry) ** 2) if okpos else None
    m = (
        sep - 1.5 if okpos else NINF,
        vis - 0.6 if okvis else NINF,
        vis - 0.4 if okvis else NINF,
        min(1.0 if side == "right" else -1.0, 1.0 - sep) if okpos and okside else NINF,
        sep - 0.5 if okpos else NINF,
        (1.0 if guiding else -1.0) if okg else NINF,
        vis - 0.25 if okvis else NINF,
        0.3 - speed if okspeed else NINF,
    )
    chains = {"continue": [("continue", (0, 1)), ("slow", (0, 2)), ("pause", (0,)), ("stop", ())],
              "manual_follow": [("manual_follow", (3, 4, 5, 6, 7)), ("pause", (0,)), ("stop", ())]}
    active, binding = set(), []
    cand = request or "continue"
    for b, req in chains[cand]:
        viol = [i for i in req if not m[i] >= 0]
        if not viol:
            return b, tuple(sorted(active)), tuple(binding) if b != cand else (), m
        active.update(viol)
        binding = viol
    return "stop", tuple(sorted(active)), tuple(binding), m


def hand_batch(c):
    """The same envelope in hand-written numpy: all eight margins, fail-safe masks, decision."""
    hx, hy, rx, ry = c["human.x"], c["human.y"], c["robot.x"], c["robot.y"]
    vis, speed, guiding = c["env.visibility"], c["robot.speed"], c["human.guiding"]
    side = c["human.side"]
    okpos = (np.abs(hx) <= 30) & (np.abs(hy) <= 30) & (np.abs(rx) <= 30) & (np.abs(ry) <= 30)
    okvis = (vis >= 0) & (vis <= 1)
    okspeed = (speed >= 0) & (speed <= 2)
    right = side == "right"
    okside = right | (side == "left") | (side == "front") | (side == "back")
    sep = np.sqrt((hx - rx) ** 2 + (hy - ry) ** 2)
    m = {"proximity": np.where(okpos, sep - 1.5, -np.inf),
         "visibility": np.where(okvis, vis - 0.6, -np.inf),
         "visibility_slow": np.where(okvis, vis - 0.4, -np.inf),
         "guidance_zone": np.where(okpos & okside, np.minimum(np.where(right, 1.0, -1.0), 1.0 - sep), -np.inf),
         "guide_clearance": np.where(okpos, sep - 0.5, -np.inf),
         "guiding": np.where(guiding, 1.0, -1.0),
         "guide_visible": np.where(okvis, vis - 0.25, -np.inf),
         "follow_speed": np.where(okspeed, 0.3 - speed, -np.inf)}
    h = {k: v >= 0 for k, v in m.items()}
    prox = h["proximity"]
    out = np.where(prox & h["visibility"], "continue",
                   np.where(prox & h["visibility_slow"], "slow", np.where(prox, "pause", "stop")))
    return out, m


def states(n, seed=1):
    rng = np.random.default_rng(seed)
    cols = {"robot.x": rng.uniform(-10, 10, n), "robot.y": rng.uniform(-10, 10, n),
            "robot.speed": rng.uniform(0, 2, n), "robot.load": rng.uniform(0, 800, n),
            "env.visibility": rng.uniform(0, 1, n),
            "human.side": rng.choice(["left", "right", "front", "back"], n),
            "human.guiding": rng.random(n) < 0.3,
            "env.occluder": rng.choice(["none", "forklift", "materials"], n),
            "env.occluder_zone": rng.choice(["none", "zone_a", "zone_b", "zone_c"], n),
            "env.occluder_near": rng.choice(["none", "column", "stack"], n)}
    cols["human.x"] = cols["robot.x"] + rng.uniform(-4, 4, n)
    cols["human.y"] = cols["robot.y"] + rng.uniform(-4, 4, n)
    return cols


def best_of(fn, repeat=5):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    cols = states(2000)
    dicts = [{k: v[i].item() for k, v in cols.items()} for i in range(2000)]
    for s in dicts[:200]:                       # the two agree before we time them
        assert ENV.decide(s).behaviour == hand_decide(s)[0]
    ours = best_of(lambda: [ENV.decide(s) for s in dicts]) / len(dicts)
    hand = best_of(lambda: [hand_decide(s) for s in dicts]) / len(dicts)
    print(f"decide (per state)          certexplain {ours * 1e6:7.2f} us   hand-written {hand * 1e6:7.2f} us"
          f"   ratio {ours / hand:4.2f}x   (target <= 3x)")

    big = states(200_000, seed=2)
    b_ours = best_of(lambda: ENV.decide_batch(big), 3)
    b_hand = best_of(lambda: hand_batch(big), 3)
    got = ENV.decide_batch(big).behaviour
    assert (got == hand_batch(big)[0]).all()
    print(f"decide_batch (200,000)      certexplain {b_ours * 1e3:7.1f} ms   hand-written numpy {b_hand * 1e3:7.1f} ms"
          f"   ratio {b_ours / b_hand:4.2f}x   (target <= 3x)")

    decisions = [ENV.decide(s) for s in dicts]
    with tempfile.TemporaryDirectory() as d:
        n = 100_000
        with TraceWriter(Path(d) / "t.jsonl", ENV) as w:
            t0 = time.perf_counter()
            for i in range(n):
                w.append(decisions[i % len(decisions)], t=i * 0.01)
            dt = time.perf_counter() - t0
    print(f"trace append                {n / dt:9,.0f} records/s (flush per record)   (target >= 50,000/s)")


if __name__ == "__main__":
    main()
