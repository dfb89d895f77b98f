"""Uncertainty benchmarks, measured side by side in one run (docs/uncertainty.md).

1. robust `Envelope.decide` (readings are boxes: positions +-0.1 m, visibility +-0.02) vs
   the exact point decision of the same envelope on the same states;  target: <= 2x.
2. robust `decide_batch` on 200,000 states vs the exact point batch;  target: <= 2x.
3. How conservative the runtime's bound is: for each constraint whose margin reads a
   boxed variable, the runtime's sound lower bound of the worst case against the solver's
   exact worst case (z3 bisection to 1e-9) over the same box, on random states of every
   shipped spec that declares an uncertainty; and how often the runtime calls a
   constraint uncertain that holds over the whole box exactly.

Run: python benchmarks/bench_uncertainty.py [--quick]
"""
from __future__ import annotations

import random
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import certexplain
from certexplain.envelope import Envelope
from certexplain.explain.uncertainty import extreme
from certexplain.ir.rewrite import margin
from certexplain.ir.walk import variables

ROOT = Path(__file__).resolve().parent.parent
QUICK = "--quick" in sys.argv


def construction_state(r: random.Random) -> dict:
    return {"human.x": r.uniform(-4, 4), "human.y": r.uniform(-4, 4), "human.side": r.choice(
        ["left", "right", "front", "back"]), "human.guiding": r.random() < 0.5,
        "robot.x": r.uniform(-1, 1), "robot.y": r.uniform(-1, 1), "robot.speed": r.uniform(0, 0.6),
        "robot.load": 200.0, "env.visibility": r.uniform(0.2, 0.9), "env.occluder": "none",
        "env.occluder_zone": "none", "env.occluder_near": "none"}


def best(f, repeat=5):
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return min(out)


def bench_decide(env, states):
    exact = lambda: [Envelope.decide(env, s) for s in states]       # the point controller
    robust = lambda: [env.decide(s) for s in states]
    exact(); robust()
    te, tr = best(exact), best(robust)
    n = len(states)
    print(f"1. decide, {n} states:   exact {te / n * 1e6:7.2f} us/decision   robust {tr / n * 1e6:7.2f} "
          f"us/decision   ratio {tr / te:.2f}x (target <= 2x)")
    return tr / te


def bench_batch(env, n):
    rng = np.random.default_rng(1)
    cols = {"human.x": rng.uniform(-4, 4, n), "human.y": rng.uniform(-4, 4, n),
            "human.side": rng.choice(["left", "right", "front", "back"], n), "human.guiding": rng.random(n) < 0.5,
            "robot.x": rng.uniform(-1, 1, n), "robot.y": rng.uniform(-1, 1, n), "robot.speed": rng.uniform(0, 0.6, n),
            "robot.load": np.full(n, 200.0), "env.visibility": rng.uniform(0.2, 0.9, n),
            "env.occluder": np.full(n, "none"), "env.occluder_zone": np.full(n, "none"),
            "env.occluder_near": np.full(n, "none")}
    exact = lambda: env.decide_batch(cols, points=True)
    robust = lambda: env.decide_batch(cols)
    exact(); robust()
    te, tr = best(exact, 3), best(robust, 3)
    print(f"2. decide_batch, {n} states:   exact {te * 1e3:7.1f} ms   robust {tr * 1e3:7.1f} ms   "
          f"ratio {tr / te:.2f}x (target <= 2x)")
    return tr / te


def conservativeness(env, make_state, n):
    """Per constraint: gaps (exact worst case - runtime bound), and status disagreements."""
    low = env.lowering("exact")
    declared = {v for v, x in env.spec.variables.items() if x.uncertainty}
    nodes = {c: low.prepare(margin(k.holds)) for c, k in env.spec.constraints.items()}
    nodes = {c: m for c, m in nodes.items() if variables(m) & declared}
    r = random.Random(7)
    gaps = {c: [] for c in nodes}
    wrong_status, checked, open_ = 0, 0, 0
    for _ in range(n):
        s = make_state(r)
        bounds = env.robust().bounds(s)
        for c, m in nodes.items():
            lo = bounds[c][0]
            e = extreme(env, s, m)
            if not e.converged or e.bound is None:
                open_ += 1
                continue
            exact = float(e.reached)
            if lo > exact + 1e-9:
                raise AssertionError(f"unsound bound: {c} {s} runtime {lo} > exact {exact}")
            gaps[c].append((exact - lo, float(e.bound) - lo))
            checked += 1
            wrong_status += (lo < 0 <= exact)
    return gaps, checked, wrong_status, open_


def ssm_state(env):
    spec = env.spec

    def make(r: random.Random) -> dict:
        out = {}
        for k, v in spec.variables.items():
            if v.type.kind == "real":
                lo, hi = v.range
                out[k] = r.uniform(lo, min(hi, lo + (hi - lo) * 0.3))
            elif v.type.kind == "int":
                out[k] = r.randint(int(v.range[0]), int(v.range[1]))
            elif v.type.kind == "bool":
                out[k] = r.random() < 0.5
            else:
                out[k] = r.choice(list(v.type.values))
        return out
    return make


def main():
    env = certexplain.load(ROOT / "specs" / "construction_noisy.toml")
    r = random.Random(3)
    states = [construction_state(r) for _ in range(2000 if QUICK else 20000)]
    bench_decide(env, states)
    bench_batch(env, 20000 if QUICK else 200000)
    n = 20 if QUICK else 100
    print(f"3. runtime bound vs the solver's exact worst case ({n} random states per spec):")
    for name in ("construction_noisy.toml", "construction.toml", "ssm_iso15066.toml"):
        e = certexplain.load(ROOT / "specs" / name, lenient=True)
        if not any(v.uncertainty for v in e.spec.variables.values()):
            print(f"   {name}: declares no uncertainty (skipped)")
            continue
        make = construction_state if name.startswith("construction") else ssm_state(e)
        gaps, checked, wrong, open_ = conservativeness(e, make, n)
        for c, g in gaps.items():
            if g:
                up = [a for a, _ in g]
                print(f"   {name} {c:16} exact worst case - runtime bound: median {statistics.median(up):.3g}, "
                      f"max {max(up):.3g} ({len(g)} boxes; upper estimates: the solver's bisection stops at a "
                      f"relative 1e-9; largest gap proved: {max(b for _, b in g):.3g})")
        print(f"   {name}: {checked} bounds checked, all sound; runtime says uncertain where the exact "
              f"worst case holds: {wrong} ({wrong / max(checked, 1):.1%}); solver open: {open_}")


if __name__ == "__main__":
    main()
