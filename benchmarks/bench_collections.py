"""Collections benchmarks, measured side by side in one run (issue 9).

1. `decide` with 20 workers and 5 forklifts vs a hand-written Python loop over the same
   members (same fail-safe validation, margins, fallback chain);  target: <= 2x.  Also
   the multi-human SSM spec with 20 humans.
2. `decide_batch` (padded member columns, presence from the count) vs hand-written numpy
   on the same columns;  target: <= 2x.  Three envelopes: the linear crowd cell, the
   multi-human SSM spec with 20 humans, the construction site with 20 workers and 5
   forklifts (Euclidean, a nested worker x forklift quantifier).
3. A counterfactual moving two of five workers, proved optimal (l1, linear crowd cell),
   vs the closed-form optimum;  target: <= 1 s.  The same with Euclidean distances, l1 and
   l2: the multi-human SSM spec (the robot's speed shared by every human) and the site
   with five workers (vs the closed form: radial exits, one-axis exits), proved part by
   part (explain/separate.py); the first call, then the best of three.
4. `prove` of a 6-worker envelope (specs/ssm_multi_human.toml, max = 6);  target: <= 60 s.
5. How `check` and `prove` grow with max = 1, 2, 4, 8 (the crowd cell), as ratios to max 1.

Run: python benchmarks/bench_collections.py
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

import certexplain
from certexplain.loader import load_text
from certexplain.envelope import Envelope
from certexplain.verify.check import check
from certexplain.verify.prove import prove

ROOT = Path(__file__).resolve().parent.parent
CROWD = (ROOT / "benchmarks" / "envelopes" / "crowd.toml").read_text()
D_MIN, D_SLOW, D_FORK, NEAR, CROWD_MAX = 1.5, 0.8, 2.0, 3.0, 2
NINF = float("-inf")


def crowd(workers: int, forklifts: int) -> Envelope:
    text = CROWD.replace("max = 8", f"max = {workers}", 1).replace("max = 4", f"max = {forklifts}", 1)
    return Envelope(load_text(text, "crowd.toml"))


def _num(v) -> bool:
    return (v.__class__ is float or v.__class__ is int) and -20 <= v <= 20


def _ok_list(ws, mx, fields) -> bool:
    if ws.__class__ is not list or len(ws) > mx:
        return False
    ids = set()
    for m in ws:
        if m.__class__ is not dict:
            return False
        i = m.get("id")
        if i is not None:
            if i in ids:
                return False
            ids.add(i)
        for f, kind in fields:
            v = m.get(f)
            if kind == "num" and not _num(v):
                return False
            if kind == "bool" and v is not True and v is not False:
                return False
    return True


def hand_decide(s, mw=20, mf=5):
    """The crowd envelope by hand over member lists (fail-safe per list)."""
    rx, ry = s.get("robot.x"), s.get("robot.y")
    okr = _num(rx) and _num(ry)
    ws, fs = s.get("workers"), s.get("forklifts", [])
    okw = okr and _ok_list(ws, mw, (("x", "num"), ("y", "num")))
    okf = _ok_list(fs, mf, (("x", "num"), ("y", "num"), ("moving", "bool")))
    if okw:
        seps = [abs(w["x"] - rx) + abs(w["y"] - ry) for w in ws]
        lo = min(seps, default=math.inf)
        clearance, close = lo - D_MIN, lo - D_SLOW
        crowded = CROWD_MAX - sum(1 for d in seps if d <= NEAR)
    else:
        clearance = close = crowded = NINF
    if okw and okf:
        forks = math.inf
        for w in ws:
            for f in fs:
                g = abs(w["x"] - f["x"]) + abs(w["y"] - f["y"]) - D_FORK
                m = max(g, 1.0 if not f["moving"] else -1.0)
                if m < forks:
                    forks = m
    else:
        forks = NINF
    if clearance >= 0 and crowded >= 0 and forks >= 0:
        return "full", (clearance, close, crowded, forks)
    if close >= 0 and forks >= 0:
        return "slow", (clearance, close, crowded, forks)
    return "stop", (clearance, close, crowded, forks)


def states(n, mw, mf, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        rx, ry = rng.uniform(-5, 5, 2).tolist()
        ws = [{"id": f"w{i}", "x": rx + float(rng.uniform(-8, 8)), "y": ry + float(rng.uniform(-8, 8))}
              for i in range(int(rng.integers(mw // 2, mw + 1)))]
        fs = [{"id": f"f{i}", "x": float(rng.uniform(-15, 15)), "y": float(rng.uniform(-15, 15)),
               "moving": bool(rng.random() < 0.5)} for i in range(mf)]
        out.append({"robot.x": rx, "robot.y": ry, "workers": ws, "forklifts": fs})
    return out


def columns(n, mw, mf, seed):
    """Padded member columns: counts, (n, max) fields; padding is NaN / True (never read)."""
    rng = np.random.default_rng(seed)
    rx, ry = rng.uniform(-5, 5, n), rng.uniform(-5, 5, n)
    cw = rng.integers(0, mw + 1, n)
    wx = np.clip(rx[:, None] + rng.uniform(-8, 8, (n, mw)), -20, 20)
    wy = np.clip(ry[:, None] + rng.uniform(-8, 8, (n, mw)), -20, 20)
    pad = np.arange(mw)[None, :] >= cw[:, None]
    wx[pad] = np.nan
    wy[pad] = np.nan
    return {"robot.x": rx, "robot.y": ry, "workers": cw, "workers.x": wx, "workers.y": wy,
            "forklifts": np.full(n, mf), "forklifts.x": rng.uniform(-15, 15, (n, mf)),
            "forklifts.y": rng.uniform(-15, 15, (n, mf)), "forklifts.moving": rng.random((n, mf)) < 0.5}


def hand_batch(c, mw=20):
    """The crowd envelope in hand-written numpy on the same padded columns, fail-safe masks
    included."""
    rx, ry, cw = c["robot.x"], c["robot.y"], c["workers"]
    there = np.arange(c["forklifts.x"].shape[1])[None, :] < c["forklifts"][:, None]
    here = np.arange(mw)[None, :] < cw[:, None]
    sep = np.abs(c["workers.x"] - rx[:, None]) + np.abs(c["workers.y"] - ry[:, None])
    lo = np.where(here, sep, np.inf).min(axis=1)
    clearance, close = lo - D_MIN, lo - D_SLOW
    crowded = CROWD_MAX - (here & (sep <= NEAR)).sum(axis=1)
    g = (np.abs(c["workers.x"][:, :, None] - c["forklifts.x"][:, None, :])
         + np.abs(c["workers.y"][:, :, None] - c["forklifts.y"][:, None, :]) - D_FORK)
    m = np.maximum(g, np.where(c["forklifts.moving"], -1.0, 1.0)[:, None, :])
    forks = np.where(here[:, :, None] & there[:, None, :], m, np.inf).min(axis=(1, 2))
    okr = (np.abs(rx) <= 20) & (np.abs(ry) <= 20)
    okw = okr & (cw >= 0) & (cw <= mw) & ((np.abs(c["workers.x"]) <= 20) & (np.abs(c["workers.y"]) <= 20)
                                         | ~here).all(axis=1)
    cf = c["forklifts"]
    okf = (cf >= 0) & (cf <= c["forklifts.x"].shape[1]) & (
        (np.abs(c["forklifts.x"]) <= 20) & (np.abs(c["forklifts.y"]) <= 20) | ~there).all(axis=1)
    forks = np.where(okw & okf, forks, -np.inf)
    clearance, close, crowded = (np.where(okw, m, -np.inf) for m in (clearance, close, crowded))
    full = (clearance >= 0) & (crowded >= 0) & (forks >= 0)
    slow = (close >= 0) & (forks >= 0)
    return np.where(full, "full", np.where(slow, "slow", "stop"))


def ssm(humans: int) -> Envelope:
    text = (ROOT / "specs" / "ssm_multi_human.toml").read_text().replace("max = 6", f"max = {humans}", 1)
    return Envelope(load_text(text, "ssm_multi_human.toml"))


def site(workers: int, forklifts: int) -> Envelope:
    text = (ROOT / "specs" / "construction-crowd.toml").read_text()
    text = text.replace("max = 2", f"max = {forklifts}", 1).replace("max = 4", f"max = {workers}", 1)
    return Envelope(load_text(text, "construction-crowd.toml"))


def _in(v, lo, hi) -> bool:
    return (v.__class__ is float or v.__class__ is int) and lo <= v <= hi


def hand_ssm_decide(s, mh=20):
    """ISO/TS 15066 SSM over every human present, by hand over the member list."""
    rx, ry, v, hs = s.get("robot.x"), s.get("robot.y"), s.get("robot.speed"), s.get("humans")
    okv = _in(v, 0, 2)
    ok = okv and _in(rx, -10, 10) and _in(ry, -10, 10) and hs.__class__ is list and len(hs) <= mh
    if ok:
        ids = set()
        for h in hs:
            if h.__class__ is not dict or not (_in(h.get("x"), -10, 10) and _in(h.get("y"), -10, 10)
                                               and _in(h.get("speed"), 0, 3)):
                ok = False
                break
            i = h.get("id")
            if i is not None:
                if i in ids:
                    ok = False
                    break
                ids.add(i)
    full = red = NINF
    if ok:
        vr = min(v, 0.25)
        full = red = math.inf
        for h in hs:
            sep = math.sqrt((h["x"] - rx) ** 2 + (h["y"] - ry) ** 2)
            base = 0.9980000000000001 + max(h["speed"] - 1.6, 0.0) * 0.4
            full = min(full, sep - (base + v * 0.1 + v * v / 10.0))
            red = min(red, sep - (base + vr * 0.1 + vr * vr / 10.0))
    limit = 1.5 - v if okv else NINF
    if full >= 0 and limit >= 0:
        return "full_speed"
    return "reduced_speed" if red >= 0 else "protective_stop"


def ssm_states(n, mh, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        rx, ry = rng.uniform(-3, 3, 2).tolist()
        hs = [{"id": f"h{i}", "x": float(np.clip(rx + rng.uniform(-7, 7), -10, 10)),
               "y": float(np.clip(ry + rng.uniform(-7, 7), -10, 10)), "speed": float(rng.uniform(0, 2.5))}
              for i in range(int(rng.integers(mh // 2, mh + 1)))]
        out.append({"robot.x": rx, "robot.y": ry, "robot.speed": float(rng.uniform(0, 1.8)), "humans": hs})
    return out


def ssm_columns(n, mh, seed):
    rng = np.random.default_rng(seed)
    rx, ry = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
    ch = rng.integers(0, mh + 1, n)
    pad = np.arange(mh)[None, :] >= ch[:, None]
    hx = np.clip(rx[:, None] + rng.uniform(-7, 7, (n, mh)), -10, 10)
    hy = np.clip(ry[:, None] + rng.uniform(-7, 7, (n, mh)), -10, 10)
    hs = rng.uniform(0, 2.5, (n, mh))
    for a in (hx, hy, hs):
        a[pad] = np.nan
    return {"robot.x": rx, "robot.y": ry, "robot.speed": rng.uniform(0, 1.8, n), "humans": ch,
            "humans.x": hx, "humans.y": hy, "humans.speed": hs}


def hand_ssm_batch(c, mh):
    """ISO/TS 15066 SSM over every human present, in hand-written numpy (fail-safe masks
    included): S_p(h) = v_h (T_r + T_s) + C + Z_d + Z_r + faster(h) + v T_r + v^2 / (2 a_s)."""
    rx, ry, v, ch = c["robot.x"], c["robot.y"], c["robot.speed"], c["humans"]
    hx, hy, hs = c["humans.x"], c["humans.y"], c["humans.speed"]
    here = np.arange(mh)[None, :] < ch[:, None]
    sep = np.sqrt((hx - rx[:, None]) ** 2 + (hy - ry[:, None]) ** 2)
    base = 0.9980000000000001 + np.maximum(hs - 1.6, 0.0) * 0.4
    vr = np.minimum(v, 0.25)
    full = np.where(here, sep - (base + (v * 0.1)[:, None] + (v * v / 10.0)[:, None]), np.inf).min(axis=1)
    red = np.where(here, sep - (base + (vr * 0.1)[:, None] + (vr * vr / 10.0)[:, None]), np.inf).min(axis=1)
    okv = (v >= 0) & (v <= 2)
    ok = (np.abs(rx) <= 10) & (np.abs(ry) <= 10) & okv & (ch >= 0) & (ch <= mh) & (
        (np.abs(hx) <= 10) & (np.abs(hy) <= 10) & (hs >= 0) & (hs <= 3) | ~here).all(axis=1)
    full, red = np.where(ok, full, -np.inf), np.where(ok, red, -np.inf)
    limit = np.where(okv, 1.5 - v, -np.inf)
    return np.where((full >= 0) & (limit >= 0), "full_speed",
                    np.where(red >= 0, "reduced_speed", "protective_stop"))


def site_columns(n, mw, mf, seed):
    rng = np.random.default_rng(seed)
    c = columns(n, mw, mf, seed)
    c["forklifts"] = rng.integers(0, mf + 1, n)
    c["env.visibility"] = rng.uniform(0.2, 1.0, n)
    c["robot.speed"] = np.zeros(n)
    return c


def hand_site_batch(c, mw):
    """The construction site with everyone on it, in hand-written numpy (Euclidean)."""
    rx, ry, vis = c["robot.x"], c["robot.y"], c["env.visibility"]
    wx, wy, fx, fy = c["workers.x"], c["workers.y"], c["forklifts.x"], c["forklifts.y"]
    here = np.arange(mw)[None, :] < c["workers"][:, None]
    there = np.arange(fx.shape[1])[None, :] < c["forklifts"][:, None]
    sep = np.sqrt((wx - rx[:, None]) ** 2 + (wy - ry[:, None]) ** 2)
    prox = np.where(here, sep, np.inf).min(axis=1) - 1.5
    d = np.sqrt((wx[:, :, None] - fx[:, None, :]) ** 2 + (wy[:, :, None] - fy[:, None, :]) ** 2) - 2.0
    m = np.maximum(d, np.where(c["forklifts.moving"], -1.0, 1.0)[:, None, :])
    room = np.where(here[:, :, None] & there[:, None, :], m, np.inf).min(axis=(1, 2))
    inside = lambda a: (a >= -30) & (a <= 30)
    okw = inside(rx) & inside(ry) & (c["workers"] <= mw) & (inside(wx) & inside(wy) | ~here).all(axis=1)
    okf = (c["forklifts"] <= fx.shape[1]) & (inside(fx) & inside(fy) | ~there).all(axis=1)
    okv = (vis >= 0) & (vis <= 1)
    prox = np.where(okw, prox, -np.inf)
    room = np.where(okw & okf, room, -np.inf)
    vis_ok, slow_ok = okv & (vis >= 0.6), okv & (vis >= 0.4)
    near = prox >= 0
    return np.where(near & vis_ok & (room >= 0), "continue",
                    np.where(near & slow_ok, "slow", np.where(near, "pause", "stop")))


def best_of(fn, repeat=5):
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def timed(fn):
    t = time.perf_counter()
    r = fn()
    return r, time.perf_counter() - t


def main() -> None:
    env = crowd(20, 5)
    ss = states(1000, 20, 5, seed=1)
    for s in ss:
        assert env.decide(s).behaviour == hand_decide(s)[0]
    ours = best_of(lambda: [env.decide(s) for s in ss]) / len(ss)
    hand = best_of(lambda: [hand_decide(s) for s in ss]) / len(ss)
    print(f"decide, 20 workers + 5 forklifts   certexplain {ours * 1e6:8.1f} us   hand-written loop "
          f"{hand * 1e6:8.1f} us   ratio {ours / hand:5.2f}x   (target <= 2x)")
    e, hs = ssm(20), ssm_states(1000, 20, seed=5)
    for s in hs:
        assert e.decide(s).behaviour == hand_ssm_decide(s)
    ours = best_of(lambda: [e.decide(s) for s in hs]) / len(hs)
    hand = best_of(lambda: [hand_ssm_decide(s) for s in hs]) / len(hs)
    print(f"decide, SSM 20 humans (Euclidean)  certexplain {ours * 1e6:8.1f} us   hand-written loop "
          f"{hand * 1e6:8.1f} us   ratio {ours / hand:5.2f}x   (target <= 2x)")

    cols = columns(100_000, 20, 5, seed=2)
    assert (env.decide_batch(cols).behaviour == hand_batch(cols)).all()
    b_ours = best_of(lambda: env.decide_batch(cols), 3)
    b_hand = best_of(lambda: hand_batch(cols), 3)
    print(f"decide_batch 100,000 (20 + 5)      certexplain {b_ours * 1e3:8.1f} ms   hand-written numpy "
          f"{b_hand * 1e3:8.1f} ms   ratio {b_ours / b_hand:5.2f}x   (target <= 2x)")
    for label, e, c, hand in (
            ("SSM, 20 humans (Euclidean)", ssm(20), ssm_columns(100_000, 20, 3),
             lambda c: hand_ssm_batch(c, 20)),
            ("site, 20 + 5 (Euclidean)", site(20, 5), site_columns(100_000, 20, 5, 4),
             lambda c: hand_site_batch(c, 20))):
        assert (e.decide_batch(c).behaviour == hand(c)).all(), label
        b_ours = best_of(lambda: e.decide_batch(c), 3)
        b_hand = best_of(lambda: hand(c), 3)
        print(f"decide_batch 100,000 {label:<14}certexplain {b_ours * 1e3:8.1f} ms   hand-written numpy "
              f"{b_hand * 1e3:8.1f} ms   ratio {b_ours / b_hand:5.2f}x   (target <= 2x)")

    five = crowd(8, 4)
    s = {"robot.x": 0.0, "robot.y": 0.0, "forklifts": [],
         "workers": [{"id": f"w{i}", "x": x, "y": y} for i, (x, y) in
                     enumerate([(0.7, 0.3), (-0.4, 0.9), (6, 1), (-7, 2), (3, -8)], 1)]}
    a, t = timed(lambda: five.counterfactual(s, "full"))
    moved = sorted({k.split("]")[0] + "]" for k in a.changes})
    print(f"counterfactual, 2 of 5 workers     {t * 1e3:8.0f} ms   {a.status}, cost {a.cost:.5f} "
          f"(closed form 0.70000, lower bound {a.lower_bound:.5f}), moves {', '.join(moved)}   (target <= 1 s)")
    multi = certexplain.load(ROOT / "specs" / "ssm_multi_human.toml")
    h = {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.2,
         "humans": [{"id": f"h{i}", "x": x, "y": y, "speed": 0.0} for i, (x, y) in
                    enumerate([(0.6, 0.3), (-0.5, 0.6), (4, 4), (-5, 2), (3, -6)], 1)]}
    pts = [(0.7, 0.3), (-0.4, 0.9), (6.0, 1.0), (-7.0, 2.0), (3.0, -5.0)]
    w = {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.5, "env.visibility": 0.9, "forklifts": [],
         "workers": [{"id": f"w{i}", "x": x, "y": y} for i, (x, y) in enumerate(pts, 1)]}
    exits = {"l2": math.sqrt(sum(max(0.0, 1.5 - math.hypot(x, y)) ** 2 for x, y in pts)),
             "l1": sum(min(math.sqrt(max(0.0, 2.25 - y * y)) - abs(x), math.sqrt(max(0.0, 2.25 - x * x)) - abs(y))
                       for x, y in pts if math.hypot(x, y) < 1.5)}
    for label, e, s, target, metrics in (("SSM 2 of 5 humans", multi, h, "full_speed", ("l1", "l2")),
                                         ("site 2 of 5 workers", site(5, 2), w, "continue", ("l1", "l2"))):
        for metric in metrics:
            a, t = timed(lambda: e.counterfactual(s, target, metric=metric, timeout=5))
            warm = best_of(lambda: e.counterfactual(s, target, metric=metric, timeout=5), 3)
            closed = f", closed form {exits[metric]:.5f}" if e is not multi else ""
            lb = "none" if a.lower_bound is None else f"{a.lower_bound:.5f}"
            print(f"counterfactual, {label} {metric}  {t * 1e3:6.0f} ms (then {warm * 1e3:4.0f} ms)   "
                  f"{a.status}, cost {a.cost:.5f}, lower bound {lb}{closed}   (Euclidean; target <= 1 s)")

    r, t = timed(lambda: prove(multi, timeout_ms=60000))
    n = sum(o.status == "proved" for o in r.outcomes)
    print(f"prove ssm_multi_human (max 6)      {t:8.1f} s    {n}/{len(r.outcomes)} proved   (target <= 60 s)")

    base = {}
    for mx in (1, 2, 4, 8):
        e = crowd(mx, min(mx, 4))
        c, tc = timed(lambda: check(e))
        p, tp = timed(lambda: prove(e, timeout_ms=60000))
        base.setdefault("c", tc)
        base.setdefault("p", tp)
        n = sum(o.status == "proved" for o in p.outcomes)
        print(f"max {mx} workers, {min(mx, 4)} forklifts       check {tc:6.2f} s ({tc / base['c']:5.2f}x)   "
              f"prove {tp:6.2f} s ({tp / base['p']:5.2f}x, {n}/{len(p.outcomes)} proved)   "
              f"{len(c.findings)} findings")


if __name__ == "__main__":
    main()
