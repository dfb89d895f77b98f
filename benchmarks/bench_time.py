"""Time benchmarks (docs/time.md), side by side in one run.

1. `ctl.step` vs the same controller written by hand in Python (readings validated, time
   checked, margins, active and binding, fail-safe included), on three envelopes:
   tests/envelopes/dwell.toml (held_for, within, rate, previous_decision), specs/
   construction.toml (9 constraints, enums, a bool, a square root, within) and tests/
   envelopes/switch.toml (an enum, a bool, rate, within over previous_decision);
   target <= 2x. Ticks with 1% NaN readings.
2. `ctl.step` on a two-formula envelope vs RTAMT's discrete-time online monitor of the
   same formulas (held_for = `historically[0:T]` with history covering T; within = `once`);
   target: faster. Verdicts compared on 100,000 random ticks, then on the same ticks with
   NaN readings, where RTAMT reports satisfied what certexplain judges violated (fail-safe).
3. A spec without time: `ctl.step` vs `env.decide` (the same code path, the same speed).
4. `prove` of the three-operator envelope;  target <= 30 s.

Run: python benchmarks/bench_time.py   (RTAMT: pip install 'certexplain[bench]')
"""
from __future__ import annotations

import math
import random
import time
from pathlib import Path

import certexplain

ROOT = Path(__file__).resolve().parent.parent
DWELL = certexplain.load(ROOT / "tests" / "envelopes" / "dwell.toml")
CONSTRUCTION = certexplain.load(ROOT / "tests" / "envelopes" / "construction.toml")   # exact readings, as the baseline
SWITCH = certexplain.load(ROOT / "tests" / "envelopes" / "switch.toml")
N = 100_000
JITTER = 1e-6
NINF = float("-inf")

PAIR = """
[envelope]
id = "stl-pair"
version = "1.0.0"
[state.env]
v = { type = "real", range = [0, 1] }
o = { type = "bool" }
[time]
dt = [0.125, 0.125]
[constraints.settled]
holds = "held_for(env.v >= 0.6, 0.5)"
[constraints.recent]
holds = "within(env.o, 1.0)"
[behaviours]
go   = { requires = ["settled", "recent"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


class HandDwell:
    """tests/envelopes/dwell.toml by hand: readings validated, time checked, O(1) memory;
    like a Decision, each step gives the behaviour, active and binding constraints and the
    margins."""

    def __init__(self, lo=0.05, hi=0.25):
        self.lo, self.hi = lo * (1 - JITTER), hi * (1 + JITTER)
        self.last_t = None
        self.run, self.start = False, 0.0
        self.obst_last, self.unknown_last = None, None
        self.load, self.load_t = None, None
        self.prev = "protective_stop"

    def step(self, s: dict) -> str:
        conf, obst, load, t = s.get("env.camera_conf"), s.get("env.obstacle"), s.get("robot.load"), s.get("t")
        okc = conf.__class__ is float and 0.0 <= conf <= 1.0
        oko = obst is True or obst is False
        okl = load.__class__ is float and 0.0 <= load <= 20.0
        okt = t.__class__ is float and -1e12 <= t <= 1e12
        if okt and self.last_t is not None:
            gap = t - self.last_t
            okt = t > self.last_t and self.lo <= gap <= self.hi
        seen = okc and conf >= 0.6
        if okt:
            if seen:
                if not self.run:
                    self.run, self.start = True, t
            else:
                self.run = False
            if oko and obst:
                self.obst_last = t
            if not oko:
                self.unknown_last = t
        ninf = NINF
        m_seen = conf - 0.6 if okc else ninf
        m_settled = min(m_seen, t - self.start - 0.5) if okt and seen and self.run else ninf
        if okt and oko and (self.unknown_last is None or t - self.unknown_last > 1.0):
            m_cleared = min(-1.0 if obst else 1.0,
                            2.0 if self.obst_last is None else t - self.obst_last - 1.0)
        else:
            m_cleared = ninf
        if okt and okl and self.load is not None:
            r = (load - self.load) / (t - self.load_t)
            m_steady = min(2.0 - r, r + 2.0)
        else:
            m_steady = ninf
        m_prev = 1.0 if self.prev != "protective_stop" else -1.0
        if okt:
            self.load, self.load_t = (load, t) if okl else (None, None)
            self.last_t = t
        m = (m_seen, m_settled, m_cleared, m_steady, m_prev)
        viol = tuple(i for i in (0, 1, 2, 3, 4) if not m[i] >= 0)
        if not viol:
            b, active, binding = "full_speed", (), ()
        elif m_seen >= 0:
            b, active, binding = "reduced", viol, viol
        else:
            b, active, binding = "protective_stop", viol, (0,)
        self.prev = b
        return b, active, binding, m


class HandClock:
    """The tick's time as the controller reads it: a number, increasing, dt after the last
    time that advanced (within the jitter)."""

    def __init__(self, lo, hi):
        self.lo, self.hi = lo * (1 - JITTER), hi * (1 + JITTER)
        self.last = None

    def usable(self, t) -> tuple[bool, bool]:
        """(t is a valid reading, the tick's time is usable); advances the clock."""
        ok = t.__class__ is float and -1e12 <= t <= 1e12
        last = self.last
        okt = ok and (last is None or self.lo <= t - last <= self.hi)
        if ok and (last is None or t > last):
            self.last = t
        return ok, okt


def _strict(d: float) -> float:
    """The margin of a strict comparison: 0 does not hold."""
    return d if d != 0 else -5e-324


SIDES = frozenset(["left", "right", "front", "back"])
OCCLUDERS = frozenset(["none", "forklift", "materials"])
ZONES = frozenset(["none", "zone_a", "zone_b", "zone_c"])
NEAR = frozenset(["none", "column", "stack"])


class HandConstruction:
    """The construction envelope by hand (exact readings, nominal request): every reading validated, time
    checked, visibility_settled's window in O(1) memory (the last occlusion, the last tick
    that hid one, whether the last tick's time was unusable); margins, active, binding."""

    def __init__(self, lo=0.05, hi=0.5):
        self.clock = HandClock(lo, hi)
        self.occluded = None             # the last usable tick with visibility < v_min
        self.hidden = None               # the last usable tick where that was not known
        self.pending = False

    def step(self, s: dict):
        g = s.get
        hx, hy, rx, ry = g("human.x"), g("human.y"), g("robot.x"), g("robot.y")
        side, guiding, speed, load, vis = (g("human.side"), g("human.guiding"), g("robot.speed"),
                                           g("robot.load"), g("env.visibility"))
        okpos = (hx.__class__ is float and -30.0 <= hx <= 30.0 and hy.__class__ is float and -30.0 <= hy <= 30.0
                 and rx.__class__ is float and -30.0 <= rx <= 30.0 and ry.__class__ is float and -30.0 <= ry <= 30.0)
        okside = side.__class__ is str and side in SIDES
        okg = guiding is True or guiding is False
        oks = speed.__class__ is float and 0.0 <= speed <= 2.0
        okl = load.__class__ is float and 0.0 <= load <= 800.0
        okv = vis.__class__ is float and 0.0 <= vis <= 1.0
        o, z, n = g("env.occluder"), g("env.occluder_zone"), g("env.occluder_near")
        oke = (o.__class__ is str and o in OCCLUDERS and z.__class__ is str and z in ZONES
               and n.__class__ is str and n in NEAR)
        bad = not (okpos and okside and okg and oks and okl and okv and oke)
        _, okt = self.clock.usable(g("t"))
        sep = math.sqrt((hx - rx) ** 2 + (hy - ry) ** 2) if okpos else 0.0
        ninf = NINF
        low = okv and vis < 0.6
        if okv and okt:
            if low:
                m_settled = 0.6 - vis
            elif not self.pending and (self.hidden is None or t_after(s, self.hidden) > 2.0):
                age = 3.0 if self.occluded is None else s["t"] - self.occluded
                m_settled = max(_strict(0.6 - vis), min(vis - 0.6, _strict(age - 2.0)))
            else:
                m_settled = ninf
        else:
            m_settled = ninf
        m = (sep - 1.5 if okpos else ninf, vis - 0.6 if okv else ninf, m_settled,
             vis - 0.4 if okv else ninf,
             min(1.0 if side == "right" else -1.0, 1.0 - sep) if okpos and okside else ninf,
             sep - 0.5 if okpos else ninf, (1.0 if guiding else -1.0) if okg else ninf,
             vis - 0.25 if okv else ninf, 0.3 - speed if oks else ninf)
        if okt:
            t = s["t"]
            if low:
                self.occluded = t
            if not okv or self.pending:
                self.hidden = t
        self.pending = not okt
        if m[0] >= 0 and m[1] >= 0 and m[2] >= 0:
            return "continue", (), (), m, bad
        viol = tuple(c for c, i in (("proximity", 0), ("visibility", 1), ("visibility_settled", 2))
                     if not m[i] >= 0)
        if m[0] >= 0 and m[3] >= 0:
            return "slow", viol, viol, m, bad
        viol = tuple(c for c, i in (("proximity", 0), ("visibility", 1), ("visibility_settled", 2),
                                    ("visibility_slow", 3)) if not m[i] >= 0)
        binding = tuple(c for c, i in (("proximity", 0), ("visibility_slow", 3)) if not m[i] >= 0)
        if m[0] >= 0:
            return "pause", viol, binding, m, bad
        return "stop", viol, ("proximity",), m, bad


def t_after(s: dict, t0: float) -> float:
    return s["t"] - t0


class HandSwitch:
    """tests/envelopes/switch.toml by hand: readings validated (an enum, a bool, a real),
    time checked, the rate's last sample, the window over previous_decision and the last
    decision in O(1) memory; margins, active, binding."""

    def __init__(self, lo=0.4, hi=0.5):
        self.clock = HandClock(lo, hi)
        self.sample = None               # (dist, t) of the last usable tick
        self.went = None                 # the last usable tick whose previous decision was go
        self.hidden = None               # the last usable tick after an unusable one
        self.pending = False
        self.prev = "stop"

    def step(self, s: dict):
        g = s.get
        zone, beacon, dist = g("env.zone"), g("env.beacon"), g("human.dist")
        okz = zone.__class__ is str and zone in ("clear", "mixed", "restricted")
        okb = beacon is True or beacon is False
        okd = dist.__class__ is float and 0.0 <= dist <= 20.0
        _, okt = self.clock.usable(g("t"))
        ninf, prev = NINF, self.prev
        if okd and okt and self.sample is not None:
            r = (dist - self.sample[0]) / (s["t"] - self.sample[1])
            m_approach = r + 1.5
        else:
            m_approach = ninf
        if not okt:
            m_spacing = ninf
        elif prev == "go":
            m_spacing = 1.0
        elif not self.pending and (self.hidden is None or s["t"] - self.hidden > 1.0):
            m_spacing = 1.0 if self.went is None else _strict(s["t"] - self.went - 1.0)
        else:
            m_spacing = ninf
        m = (dist - 1.0 if okd else ninf,
             (1.0 if zone == "clear" else -1.0) if okz else ninf,
             (1.0 if zone != "restricted" else -1.0) if okz else ninf,
             (1.0 if beacon else -1.0) if okb else ninf,
             m_approach, m_spacing, 1.0 if prev != "stop" else -1.0)
        if okt:
            t = s["t"]
            self.sample = (dist, t) if okd else None
            if prev == "go":
                self.went = t
            if self.pending:
                self.hidden = t
        else:
            self.sample = None
        self.pending = not okt
        if m[0] >= 0 and m[1] >= 0 and m[3] >= 0 and m[4] >= 0 and m[5] >= 0 and m[6] >= 0:
            b, active, binding = "go", (), ()
        else:
            viol = tuple(c for c, i in SWITCH_GO if not m[i] >= 0)
            if m[0] >= 0 and m[2] >= 0:
                b, active, binding = "creep", viol, viol
            else:
                b = "stop"
                active = tuple(c for c, i in SWITCH_ALL if not m[i] >= 0)
                binding = tuple(c for c, i in (("distance", 0), ("not_restricted", 2)) if not m[i] >= 0)
        self.prev = b
        return b, active, binding, m


SWITCH_GO = (("distance", 0), ("zone_clear", 1), ("beacon", 3), ("approach", 4),
             ("resume_spacing", 5), ("not_from_stop", 6))
SWITCH_ALL = (("distance", 0), ("zone_clear", 1), ("not_restricted", 2), ("beacon", 3),
              ("approach", 4), ("resume_spacing", 5), ("not_from_stop", 6))


def construction_ticks(n: int, seed: int = 3, nan: float = 0.0) -> list[dict]:
    rng = random.Random(seed)
    t, vis, hx, hy, out = 5.0, 0.8, 4.0, 0.0, []
    for _ in range(n):
        vis = min(1.0, max(0.0, vis + rng.choice([-0.2, -0.05, 0.0, 0.05, 0.1]) + 0.1 * (0.75 - vis)))
        hx = min(30.0, max(-30.0, hx + rng.uniform(-0.4, 0.4) + 0.05 * (4.0 - hx)))
        hy = min(30.0, max(-30.0, hy + rng.uniform(-0.4, 0.4) - 0.05 * hy))
        v = math.nan if rng.random() < nan else vis
        out.append({"human.x": hx, "human.y": hy, "human.side": rng.choice(["front", "right", "left"]),
                    "human.guiding": rng.random() < 0.1, "robot.x": 0.0, "robot.y": 0.0,
                    "robot.speed": 0.8, "robot.load": 350.0, "env.visibility": v,
                    "env.occluder": "forklift" if vis < 0.6 else "none",
                    "env.occluder_zone": "zone_c" if vis < 0.6 else "none",
                    "env.occluder_near": "column" if vis < 0.6 else "none", "t": t})
        t += rng.uniform(0.05, 0.5)
    return out


def switch_ticks(n: int, seed: int = 5, nan: float = 0.0) -> list[dict]:
    rng = random.Random(seed)
    t, dist, zone, out = 2.0, 5.0, "clear", []
    for _ in range(n):
        dist = min(20.0, max(0.0, dist + rng.choice([-0.7, -0.2, 0.0, 0.2, 0.4]) + 0.1 * (5.0 - dist)))
        if rng.random() < 0.1:
            zone = rng.choice(["clear", "clear", "mixed", "restricted"])
        d = math.nan if rng.random() < nan else dist
        out.append({"env.zone": zone, "env.beacon": rng.random() < 0.9, "human.dist": d, "t": t})
        t += rng.uniform(0.4, 0.5)
    return out


def dwell_ticks(n: int, seed: int = 7, nan: float = 0.0) -> list[dict]:
    rng = random.Random(seed)
    t, conf, load, out = 10.0, 0.7, 5.0, []
    for _ in range(n):
        conf = min(1.0, max(0.0, conf + rng.choice([-0.15, -0.05, 0.0, 0.05, 0.1])))
        load = min(20.0, max(0.0, load + rng.choice([0.0, 0.0, 0.1, -0.1, 0.6])))
        c = math.nan if rng.random() < nan else conf
        out.append({"env.camera_conf": c, "env.obstacle": rng.random() < 0.02,
                    "robot.load": load, "t": t})
        t += rng.uniform(0.05, 0.25)
    return out


def pair_ticks(n: int, seed: int = 11, nan: float = 0.0) -> list[tuple[float, bool]]:
    rng = random.Random(seed)
    v, out = 0.7, []
    for _ in range(n):
        v = min(1.0, max(0.0, v + rng.choice([-0.2, -0.05, 0.0, 0.05, 0.15])))
        out.append((math.nan if rng.random() < nan else v, rng.random() < 0.08))
    return out


def best_of(fn, repeat=3) -> float:
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def bench_hand(name: str, env, hand_class, ticks: list[dict]) -> None:
    ours = [None] * N
    hand = [None] * N

    def run_ours():
        ctl = env.controller()
        for i, s in enumerate(ticks):
            d = ctl.step(s)
            ours[i] = d.behaviour

    def run_hand():
        h = hand_class()
        for i, s in enumerate(ticks):
            hand[i] = h.step(s)[0]

    a, b = best_of(run_ours), best_of(run_hand)
    agree = sum(x == y for x, y in zip(ours, hand))
    print(f"ctl.step {name:22} certexplain {a / N * 1e6:6.2f} us   hand-written {b / N * 1e6:6.2f} us"
          f"   ratio {a / b:4.2f}x  (target <= 2x)   decisions agree {agree:,}/{N:,}")


def rtamt_monitors():
    import rtamt
    out = []
    for text in ("out = (historically[0:4](v >= 0.6)) and (once[4:4](v <= 2))",
                 "out = once[0:8](o >= 0.5)"):
        spec = rtamt.StlDiscreteTimeSpecification()
        spec.declare_var("v", "float")
        spec.declare_var("o", "float")
        spec.declare_var("out", "float")
        spec.spec = text
        spec.parse()
        out.append(spec)
    return out


def bench_rtamt() -> None:
    try:
        import rtamt  # noqa: F401
    except ImportError:
        print("RTAMT                          not installed (pip install 'certexplain[bench]'): skipped")
        return
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "pair.toml"
        p.write_text(PAIR)
        env = certexplain.load(p)

    def ours(ticks):
        ctl = env.controller()
        out = []
        for i, (v, o) in enumerate(ticks):
            d = ctl.step({"env.v": v, "env.o": o, "t": i * 0.125})
            m = d.margins
            out.append((m["settled"] >= 0, m["recent"] >= 0))
        return out

    def theirs(ticks):
        a, b = rtamt_monitors()
        out = []
        for i, (v, o) in enumerate(ticks):
            x = a.update(i, [("v", v), ("o", 1.0 if o else 0.0)])
            y = b.update(i, [("v", v), ("o", 1.0 if o else 0.0)])
            out.append((x >= 0, y >= 0))
        return out

    ticks = pair_ticks(N)
    res = {}
    ta = best_of(lambda: res.__setitem__("ours", ours(ticks)), 2)
    tb = best_of(lambda: res.__setitem__("theirs", theirs(ticks)), 2)
    agree = sum(x == y for x, y in zip(res["ours"], res["theirs"]))
    print(f"ctl.step vs RTAMT (2 formulas) certexplain {ta / N * 1e6:6.2f} us   RTAMT {tb / N * 1e6:6.2f} us"
          f"   ratio {ta / tb:4.2f}x  (target < 1x)   verdicts agree {agree:,}/{N:,}")
    bad = pair_ticks(N, nan=0.01)
    o, r = ours(bad), theirs(bad)
    nan_window = [i for i in range(N) if any(math.isnan(bad[j][0]) for j in range(max(0, i - 4), i + 1))]
    rt_sat = sum(1 for i in nan_window if r[i][0])
    ce_sat = sum(1 for i in nan_window if o[i][0])
    print(f"  with 1% NaN readings: of {len(nan_window):,} ticks with a NaN in the held_for window, "
          f"RTAMT reports {rt_sat:,} satisfied, certexplain {ce_sat:,} (fail-safe)")


def bench_memoryless() -> None:
    env = certexplain.load(ROOT / "specs" / "palletizing.toml")
    from hypothesis import HealthCheck, given, settings
    from certexplain.testing import states
    pool = []

    @settings(max_examples=200, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(states(env))
    def draw(s):
        pool.append(s)

    draw()
    ticks = [dict(pool[i % len(pool)]) for i in range(N)]      # as many distinct dicts as with_t
    with_t = [{**s, "t": float(i)} for i, s in enumerate(ticks)]
    ctl = env.controller()
    a = best_of(lambda: [ctl.step(s) for s in with_t])
    b = best_of(lambda: [env.decide(s) for s in ticks])
    print(f"spec without time (palletizing) ctl.step {a / N * 1e6:6.2f} us   env.decide {b / N * 1e6:6.2f} us"
          f"   ratio {a / b:4.2f}x")


def bench_prove() -> None:
    from certexplain.verify.prove import prove
    t = time.perf_counter()
    rep = prove(DWELL)
    s = time.perf_counter() - t
    st = {o.obligation.id: f"{o.status}(k={o.obligation.depth})" for o in rep.outcomes}
    print(f"prove dwell.toml (3 operators + previous_decision)  {s:5.1f} s  (target <= 30 s)   {st}")


def main() -> None:
    bench_hand("dwell (4 operators)", DWELL, HandDwell, dwell_ticks(N, nan=0.01))
    bench_hand("construction (within)", CONSTRUCTION, HandConstruction, construction_ticks(N, nan=0.01))
    bench_hand("switch (rate, within)", SWITCH, HandSwitch, switch_ticks(N, nan=0.01))
    bench_rtamt()
    bench_memoryless()
    bench_prove()


if __name__ == "__main__":
    main()
