"""Uncertainty benchmarks, measured side by side in one run (docs/uncertainty.md).

1. robust `Envelope.decide` (readings are boxes: positions +-0.1 m, visibility +-0.02) vs
   the exact point decision of the same envelope on the same states;  target: <= 2x.
2. robust `decide_batch` on 200,000 states vs the exact point batch;  target: <= 2x.
3. How conservative the runtime's bound is: for each constraint whose margin reads a
   boxed variable, the runtime's sound lower bound of the worst case against the solver's
   exact worst case (z3 bisection to a relative 1e-18) over the same box, on random states
   of every shipped spec that declares an uncertainty (and of ISO/TS 15066 SSM with 1% on
   every reading); and how often the runtime calls a constraint uncertain that holds over
   the whole box exactly.
4. Robust against exact `decide` and `decide_batch` on other envelopes, each real and int
   reading given an uncertainty of 1% of its range: ISO/TS 15066 SSM (squares, a square
   root, a quotient, min), the palletizing cell (a product of readings, bools, enums), the
   paper's Table II and the palletiser test cell (int, enums), and MIXED below (a
   disjunction, |x|, max, a quotient by a reading, an int with an uncertainty); every
   robust bound checked against the exact margins at random points of its box.

Run: python benchmarks/bench_uncertainty.py [--quick]
"""
from __future__ import annotations

import random
import re
import statistics
import sys
import time
from fractions import Fraction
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


def site_columns(n: int, rng) -> dict:
    """The shipped construction site: the worker, a second worker (crew, max 1) and up to
    two forklifts, as padded member columns."""
    cols = {"human.x": rng.uniform(-4, 4, n), "human.y": rng.uniform(-4, 4, n),
            "human.side": rng.choice(["left", "right", "front", "back"], n), "human.guiding": rng.random(n) < 0.5,
            "robot.x": rng.uniform(-1, 1, n), "robot.y": rng.uniform(-1, 1, n), "robot.speed": rng.uniform(0, 0.6, n),
            "robot.load": np.full(n, 200.0), "env.visibility": rng.uniform(0.2, 0.9, n),
            "env.occluder": np.full(n, "none"), "env.occluder_zone": np.full(n, "none"),
            "env.occluder_near": np.full(n, "none"),
            "crew": rng.integers(0, 2, n), "crew.x": rng.uniform(-6, 6, (n, 1)), "crew.y": rng.uniform(-6, 6, (n, 1)),
            "forklifts": rng.integers(0, 3, n), "forklifts.x": rng.uniform(-8, 8, (n, 2)),
            "forklifts.y": rng.uniform(-8, 8, (n, 2)), "forklifts.moving": rng.random((n, 2)) < 0.5}
    return cols


def bench_site(n: int, ticks: int):
    """specs/construction.toml as shipped (time, collections, declared uncertainties): the
    robust batch over member columns vs the exact batch of the same columns, and the
    robust controller's tick vs the exact copy's (tests/envelopes/construction.toml)."""
    env = certexplain.load(ROOT / "specs" / "construction.toml")
    cols = site_columns(n, np.random.default_rng(2))
    exact = lambda: env.decide_batch(cols, points=True)
    robust = lambda: env.decide_batch(cols)
    exact(); robust()
    te, tr = best(exact, 3), best(robust, 3)
    print(f"2b. shipped construction (members, time), decide_batch {n} states:   exact {te * 1e3:7.1f} ms"
          f"   robust {tr * 1e3:7.1f} ms   ratio {tr / te:.2f}x (target <= 2x)")
    point = certexplain.load(ROOT / "tests" / "envelopes" / "construction.toml")
    r = random.Random(4)
    run = []
    for k in range(ticks):
        s = construction_state(r)
        if k % 3 == 0:
            s["crew"] = [{"x": r.uniform(-6, 6), "y": r.uniform(-6, 6)}]
        run.append({**s, "t": 0.1 * k})

    def steps(e):
        ctl = e.controller()
        return lambda: [ctl.step(s) for s in run]
    fe, fr = steps(point), steps(env)
    fe(); fr()
    te, tr = best(fe, 3), best(fr, 3)
    print(f"1b. shipped construction, ctl.step {ticks} ticks:   exact copy {te / ticks * 1e6:7.2f} us/tick"
          f"   robust {tr / ticks * 1e6:7.2f} us/tick   ratio {tr / te:.2f}x")


def conservativeness(env, make_state, n):
    """Per constraint: (proved, reached) gaps between the solver's exact worst case and the
    runtime bound (the exact worst case lies between the solver's proved lower bound and
    the value it reached, bisected to a relative 1e-18), and status disagreements."""
    low = env.lowering("exact")
    declared = {v for v, x in env.spec.variables.items() if x.uncertainty}
    nodes = {c: low.prepare(margin(k.holds)) for c, k in env.spec.constraints.items()
             if not k.collections}          # member constraints: no member in these states
    nodes = {c: m for c, m in nodes.items() if variables(m) & declared}
    r = random.Random(7)
    gaps = {c: [] for c in nodes}
    wrong_status, checked, open_ = 0, 0, 0
    for _ in range(n):
        s = make_state(r)
        bounds = env.robust().bounds(s)
        for c, m in nodes.items():
            lo = bounds[c][0]
            e = extreme(env, s, m, rel=Fraction(1, 10 ** 18))
            if not e.converged or e.bound is None:
                open_ += 1
                continue
            if Fraction(lo) > e.bound:
                raise AssertionError(f"unsound bound: {c} {s} runtime {lo} > exact {float(e.bound)}")
            gaps[c].append((float(e.bound - Fraction(lo)), float(e.reached - Fraction(lo))))
            checked += 1
            wrong_status += (lo < 0 <= e.bound)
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


MIXED = """
[envelope]
id = "mixed-noisy"
version = "1.0.0"

[parameters]
gap = { value = 1.0, unit = "m" }

[state.h]
x    = { type = "real", unit = "m", range = [-10, 10], uncertainty = 0.1 }
y    = { type = "real", unit = "m", range = [-10, 10], uncertainty = 0.1 }
n    = { type = "int", range = [0, 20], uncertainty = 1 }
mode = { type = "enum", values = ["idle", "walk", "run"] }
seen = { type = "bool" }

[state.r]
speed = { type = "real", unit = "m/s", range = [0.1, 2], uncertainty = 0.05 }
conf  = { type = "real", range = [0, 1], uncertainty = 0.02 }

[constraints.apart]
holds = "abs(h.x) + abs(h.y) >= P.gap or (h.mode == 'idle' and h.seen)"

[constraints.time]
holds = "max(abs(h.x), abs(h.y)) / r.speed >= 1.5"

[constraints.crowd]
holds = "h.n * r.speed <= 12 or r.conf >= 0.9"

[constraints.sure]
holds = "r.conf * (1 - r.speed / 4) >= 0.4 and h.mode != 'run'"

[behaviours]
fast = { requires = ["apart", "time", "crowd", "sure"], fallback = "slow" }
slow = { requires = ["apart", "sure"], fallback = "stop" }
stop = { requires = [], terminal = true }

[policy]
nominal = "fast"
"""

_DECL = re.compile(r'^(\s*[\w.]+\s*=\s*\{\s*type\s*=\s*"(real|int)".*range\s*=\s*\[\s*([^,\]]+)\s*,\s*([^\]]+)\]'
                   r'(?!.*uncertainty).*)\}\s*$')


def noisy_variant(text: str, frac: float = 0.01) -> str:
    """The spec with each real and int reading given an uncertainty of frac of its range."""
    out = []
    for line in text.splitlines():
        m = _DECL.match(line)
        if m and "[collections" not in text:
            lo, hi = float(m.group(3)), float(m.group(4))
            u = (hi - lo) * frac
            u = max(1, round(u)) if m.group(2) == "int" else float(f"{u:.3g}")
            line = f"{m.group(1).rstrip()}, uncertainty = {u} }}"
        out.append(line)
    return "\n".join(out) + "\n"


def random_columns(spec, n: int, rng) -> dict:
    cols = {}
    for k, v in spec.variables.items():
        kind = v.type.kind
        if kind == "real":
            cols[k] = rng.uniform(*map(float, v.range), n)
        elif kind == "int":
            cols[k] = rng.integers(int(v.range[0]), int(v.range[1]) + 1, n).astype(float)
        elif kind == "bool":
            cols[k] = rng.random(n) < 0.5
        else:
            cols[k] = rng.choice(list(v.type.values), n)
    return cols


def inside(spec, cols, rng) -> dict:
    """A random point of each row's box (declared uncertainty, clipped to the range)."""
    out = dict(cols)
    for k, v in spec.variables.items():
        if v.uncertainty:
            lo, hi = map(float, v.range)
            x = cols[k] + rng.uniform(-1, 1, len(cols[k])) * v.uncertainty
            if v.type.kind == "int":
                x = np.round(x)
            out[k] = np.clip(x, lo, hi)
    return out


def bench_envelopes(n: int, m: int):
    import tempfile
    rng = np.random.default_rng(5)
    sources = [(name, (ROOT / "specs" / name).read_text()) for name in
               ("ssm_iso15066.toml", "palletizing.toml", "paper_table2.toml")]
    sources += [("tests/envelopes/palletiser.toml", (ROOT / "tests" / "envelopes" / "palletiser.toml").read_text()),
                ("MIXED (in this file)", MIXED)]
    print(f"4. other envelopes, 1% uncertainty on every real/int reading ({n} states batch, {m} decide):")
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in sources:
            path = Path(tmp) / "noisy.toml"
            path.write_text(noisy_variant(text))
            env = certexplain.load(path, lenient=True)
            spec = env.spec
            cols = random_columns(spec, n, rng)
            exact = lambda: env.decide_batch(cols, points=True)
            robust = lambda: env.decide_batch(cols)
            exact(); robust()
            te, tr = best(exact, 3), best(robust, 3)
            b = robust()
            checked = 0
            for _ in range(4):
                p = env.decide_batch(inside(spec, cols, rng), points=True)
                for c in spec.constraints:
                    ok = np.isfinite(b.margins[c])
                    bad = ok & (b.margins[c] > p.margins[c])
                    if bad.any():
                        raise AssertionError(f"unsound bound: {name} {c} row {int(np.argmax(bad))}")
                    checked += int(ok.sum())
            states = [{k: (c[i].item() if hasattr(c[i], "item") else c[i]) for k, c in cols.items()}
                      for i in range(m)]
            de = lambda: [Envelope.decide(env, s) for s in states]
            dr = lambda: [env.decide(s) for s in states]
            de(); dr()
            se, sr = best(de), best(dr)
            print(f"   {name:32s} decide {sr / se:5.2f}x ({se / m * 1e6:5.1f} -> {sr / m * 1e6:5.1f} us)   "
                  f"decide_batch {tr / te:5.2f}x ({te * 1e3:6.1f} -> {tr * 1e3:6.1f} ms)   {checked} bounds sound")


def main():
    env = certexplain.load(ROOT / "specs" / "construction_noisy.toml")
    r = random.Random(3)
    states = [construction_state(r) for _ in range(2000 if QUICK else 20000)]
    bench_decide(env, states)
    bench_batch(env, 20000 if QUICK else 200000)
    bench_site(20000 if QUICK else 200000, 2000 if QUICK else 20000)
    n = 10 if QUICK else 40
    print(f"3. runtime bound vs the solver's exact worst case ({n} random states per spec):")
    shipped = sorted(p for p in (ROOT / "specs").glob("*.toml")
                     if any(v.uncertainty for v in certexplain.load(p, lenient=True).spec.variables.values()))
    cases = [(p.name, certexplain.load(p, lenient=True)) for p in shipped]
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ssm_noisy.toml"
        path.write_text(noisy_variant((ROOT / "specs" / "ssm_iso15066.toml").read_text()))
        cases.append(("ssm_iso15066 +1%", certexplain.load(path, lenient=True)))
        for name, e in cases:
            make = construction_state if name.startswith("construction") else ssm_state(e)
            gaps, checked, wrong, open_ = conservativeness(e, make, n)
            for c, g in gaps.items():
                if g:
                    up = [b for _, b in g]
                    print(f"   {name} {c:16} exact worst case - runtime bound: median {statistics.median(up):.2g}, "
                          f"max {max(up):.2g} (proved >= {min(a for a, _ in g):.2g}; {len(g)} boxes)")
            print(f"   {name}: {checked} bounds checked, all sound; runtime says uncertain where the exact "
                  f"worst case holds: {wrong} ({wrong / max(checked, 1):.1%}); solver open: {open_}")
    bench_envelopes(20000 if QUICK else 200000, 500 if QUICK else 5000)

if __name__ == "__main__":
    main()
