"""Foundation benchmarks, measured side by side in one run (issue 2).

1. `Envelope.decide` vs a hand-written Python function of the construction envelope
   (same validation, margins and fallback chain);  target: within 3x.
2. `Envelope.decide_batch` on 200,000 states vs hand-written numpy;  target: within 3x.
3. Trace append throughput (TraceWriter, flush per record);  target: >= 50,000 records/s.

Run: python benchmarks/bench_foundation.py
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import certexplain
from certexplain.trace import TraceWriter

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from hand_construction import NINF, hand_decide  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ENV = certexplain.load(ROOT / "tests" / "envelopes" / "construction.toml")   # exact readings, as the hand-written baseline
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


WAREHOUSE = certexplain.load(ROOT / "benchmarks" / "envelopes" / "warehouse.toml")
ZONES = frozenset(["aisle", "rack", "dock", "office"])
MODES = frozenset(["transit", "docking", "charging", "manual"])
DOORS = frozenset(["closed", "open", "fault"])
W_CHAINS = {"transit": [("transit", (0, 2, 3, 4, 5, 8)), ("creep", (1, 2, 3, 4, 6)),
                        ("hold", (3,)), ("estop", ())],
            "dock": [("dock", (1, 3, 5, 7, 8)), ("hold", (3,)), ("estop", ())]}


def hand_warehouse(s, request=None):
    """The warehouse envelope by hand, with the same validation (fail-safe)."""
    hx, hy, zone, vest = s.get("human.x"), s.get("human.y"), s.get("human.zone"), s.get("human.vest")
    ax, ay, speed, mode, load = (s.get("agv.x"), s.get("agv.y"), s.get("agv.speed"),
                                 s.get("agv.mode"), s.get("agv.load"))
    fx, fy, curtain, door, estop = (s.get("env.fork_x"), s.get("env.fork_y"), s.get("env.curtain"),
                                    s.get("env.door"), s.get("env.estop"))
    num = lambda v, lo, hi: (v.__class__ is float or v.__class__ is int) and lo <= v <= hi
    okh = num(hx, -50, 50) and num(hy, -50, 50)
    oka = num(ax, -50, 50) and num(ay, -50, 50)
    okf = num(fx, -50, 50) and num(fy, -50, 50)
    okz, okv = zone.__class__ is str and zone in ZONES, vest is True or vest is False
    oks, okm = num(speed, 0, 2), mode.__class__ is str and mode in MODES
    okl = load.__class__ is int and 0 <= load <= 3
    okc, okd, oke = curtain is True or curtain is False, door.__class__ is str and door in DOORS, \
        estop is True or estop is False
    d2 = (hx - ax) ** 2 + (hy - ay) ** 2 if okh and oka else None
    f2 = (fx - ax) ** 2 + (fy - ay) ** 2 if okf and oka else None
    f = lambda c: 1.0 if c else -1.0
    m = (d2 - 9.0 if d2 is not None else NINF, d2 - 1.44 if d2 is not None else NINF,
         f2 - 6.25 if f2 is not None else NINF, f(not estop) if oke else NINF,
         max(f(door == "closed"), min(f(door == "open"), f(mode == "docking"))) if okd and okm else NINF,
         max(f(curtain), f(mode != "docking")) if okc and okm else NINF,
         0.5 - speed if oks else NINF,
         (0.3 if load > 1 else 0.5) - speed if oks and okl else NINF,
         max(f(zone != "dock"), f(vest)) if okz and okv else NINF)
    cand = request or "transit"
    for b, req in W_CHAINS[cand]:
        if all(m[i] >= 0 for i in req):
            return b, m
    return "estop", m


def hand_warehouse_batch(c):
    """The warehouse envelope in hand-written numpy: margins, fail-safe masks, decision."""
    hx, hy, ax, ay, fx, fy = (c["human.x"], c["human.y"], c["agv.x"], c["agv.y"],
                              c["env.fork_x"], c["env.fork_y"])
    speed, load, zone, vest = c["agv.speed"], c["agv.load"], c["human.zone"], c["human.vest"]
    mode, door, curtain, estop = c["agv.mode"], c["env.door"], c["env.curtain"], c["env.estop"]
    inr = lambda v, lo, hi: (v >= lo) & (v <= hi)
    okh = inr(hx, -50, 50) & inr(hy, -50, 50)
    oka = inr(ax, -50, 50) & inr(ay, -50, 50)
    okf = inr(fx, -50, 50) & inr(fy, -50, 50)
    docking = mode == "docking"
    okm = docking | (mode == "transit") | (mode == "charging") | (mode == "manual")
    closed, opened = door == "closed", door == "open"
    okd = closed | opened | (door == "fault")
    atdock = zone == "dock"
    okz = atdock | (zone == "aisle") | (zone == "rack") | (zone == "office")
    oks, okl = inr(speed, 0, 2), inr(load, 0, 3) & (np.floor(load) == load)
    f = lambda b: np.where(b, 1.0, -1.0)
    d2 = (hx - ax) ** 2 + (hy - ay) ** 2
    f2 = (fx - ax) ** 2 + (fy - ay) ** 2
    ninf = -np.inf
    m = [np.where(okh & oka, d2 - 9.0, ninf), np.where(okh & oka, d2 - 1.44, ninf),
         np.where(okf & oka, f2 - 6.25, ninf), f(~estop),
         np.where(okd & okm, np.maximum(f(closed), np.minimum(f(opened), f(docking))), ninf),
         np.where(okm, np.maximum(f(curtain), f(~docking)), ninf),
         np.where(oks, 0.5 - speed, ninf),
         np.where(oks & okl, np.where(load > 1, 0.3, 0.5) - speed, ninf),
         np.where(okz, np.maximum(f(~atdock), f(vest)), ninf)]
    h = [x >= 0 for x in m]
    transit = h[0] & h[2] & h[3] & h[4] & h[5] & h[8]
    creep = h[1] & h[2] & h[3] & h[4] & h[6]
    out = np.where(transit, "transit", np.where(creep, "creep", np.where(h[3], "hold", "estop")))
    return out, m


def warehouse_states(n, seed=3):
    rng = np.random.default_rng(seed)
    cols = {"agv.x": rng.uniform(-40, 40, n), "agv.y": rng.uniform(-40, 40, n),
            "agv.speed": rng.uniform(0, 2, n), "agv.load": rng.integers(0, 4, n),
            "agv.mode": rng.choice(["transit", "docking", "charging", "manual"], n),
            "human.zone": rng.choice(["aisle", "rack", "dock", "office"], n),
            "human.vest": rng.random(n) < 0.7, "env.curtain": rng.random(n) < 0.8,
            "env.door": rng.choice(["closed", "open", "fault"], n, p=[0.7, 0.25, 0.05]),
            "env.estop": rng.random(n) < 0.02}
    for a, b in (("human.x", "agv.x"), ("human.y", "agv.y"), ("env.fork_x", "agv.x"),
                 ("env.fork_y", "agv.y")):
        cols[a] = np.clip(cols[b] + rng.uniform(-6, 6, n), -50, 50)
    return cols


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
          f"   ratio {ours / hand:4.2f}x   (target <= 1.5x)")

    big = states(200_000, seed=2)
    b_ours = best_of(lambda: ENV.decide_batch(big), 3)
    b_hand = best_of(lambda: hand_batch(big), 3)
    got = ENV.decide_batch(big).behaviour
    assert (got == hand_batch(big)[0]).all()
    print(f"decide_batch (200,000)      certexplain {b_ours * 1e3:7.1f} ms   hand-written numpy {b_hand * 1e3:7.1f} ms"
          f"   ratio {b_ours / b_hand:4.2f}x   (target <= 1.5x)")

    wcols = warehouse_states(2000)
    wdicts = [{k: v[i].item() for k, v in wcols.items()} for i in range(2000)]
    for s in wdicts:
        assert WAREHOUSE.decide(s).behaviour == hand_warehouse(s)[0]
    ours = best_of(lambda: [WAREHOUSE.decide(s) for s in wdicts]) / len(wdicts)
    hand = best_of(lambda: [hand_warehouse(s) for s in wdicts]) / len(wdicts)
    print(f"decide warehouse            certexplain {ours * 1e6:7.2f} us   hand-written {hand * 1e6:7.2f} us"
          f"   ratio {ours / hand:4.2f}x   (target <= 1.5x)")
    wbig = warehouse_states(200_000, seed=4)
    assert (WAREHOUSE.decide_batch(wbig).behaviour == hand_warehouse_batch(wbig)[0]).all()
    b_ours = best_of(lambda: WAREHOUSE.decide_batch(wbig), 3)
    b_hand = best_of(lambda: hand_warehouse_batch(wbig), 3)
    print(f"decide_batch warehouse      certexplain {b_ours * 1e3:7.1f} ms   hand-written numpy {b_hand * 1e3:7.1f} ms"
          f"   ratio {b_ours / b_hand:4.2f}x   (target <= 1.5x)")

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
