"""Benchmark `check` on generated envelopes of 10, 50, 100 and 200 constraints.

    python benchmarks/bench_check.py [--sizes 10,50,100,200] [--naive-upto 50] [--seed 1]

Prints the time per size and its growth (the empirical exponent between successive sizes),
and, at the small sizes, a naive baseline that builds a fresh solver for every question,
side by side with the incremental checker (one solver, push/pop and assumption literals).
Target: 100 constraints within 30 s."""
from __future__ import annotations

import argparse
import math
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "src"))

from certexplain.envelope import Envelope          # noqa: E402
from certexplain.loader import load_text           # noqa: E402
from certexplain.verify.check import check         # noqa: E402

SIZES = {10: 20, 50: 30, 100: 40, 200: 50}         # constraints -> variables


def generate(n_constraints: int, n_vars: int, seed: int = 1) -> str:
    """A random but well-formed envelope: linear constraints over pairs and triples of
    variables, a few enum and `abs` ones, chains of behaviours that need fewer constraints
    as they fall back, ending at an unconstrained terminal, and a few behaviours whose
    requirements conflict (so that minimal cores are part of the work)."""
    rnd = random.Random(seed * 1000 + n_constraints)
    lines = ["[envelope]", f'id = "bench-{n_constraints}"', 'version = "0"', "[parameters]"]
    for i in range(10):
        lines.append(f'p{i} = {{ value = {rnd.uniform(0.5, 4):.3f}, unit = "m" }}')
    lines.append("[state.x]")
    for i in range(n_vars - 4):
        lines.append(f'v{i} = {{ type = "real", unit = "m", range = [-10, 10] }}')
    lines.append("[state.e]")
    for i in range(4):
        lines.append(f'k{i} = {{ type = "enum", values = ["a", "b", "c"] }}')
    reals = [f"x.v{i}" for i in range(n_vars - 4)]
    n_chains = max(1, n_constraints // 20)
    n_pairs = max(1, n_chains // 2)                # conflicting pairs: lo{k} and hi{k}
    for k in range(n_pairs):
        v = reals[k % len(reals)]
        lines += [f"[constraints.lo{k}]", f'holds = "{v} >= P.p{k % 10} + 1"',
                  f"[constraints.hi{k}]", f'holds = "{v} <= P.p{k % 10}"']
    for c in range(n_constraints - 2 * n_pairs):
        lines.append(f"[constraints.c{c}]")
        kind = rnd.random()
        if kind < 0.1:
            lines.append(f'holds = "e.k{rnd.randrange(4)} != \'{rnd.choice("abc")}\'"')
            continue
        vs = rnd.sample(reals, 3 if kind < 0.5 else 2)
        terms = " + ".join(f"{rnd.uniform(-2, 2):.2f} * {v}" for v in vs)
        if kind > 0.9:
            terms = f"abs({vs[0]} - {vs[1]})"
        op = rnd.choice(["<=", ">="])
        bound = f"P.p{rnd.randrange(10)} * {rnd.uniform(1, 4):.2f}"
        lines.append(f'holds = "{terms} {op} {bound}"' if op == "<=" else
                     f'holds = "{terms} {op} -{bound}"')
    lines.append("[behaviours]")
    cids = [f"c{i}" for i in range(n_constraints - 2 * n_pairs)]
    names = []
    for ch in range(n_chains):
        pool = rnd.sample(cids, min(len(cids), rnd.randint(4, 8)))
        for level in range(4):
            name = f"b{ch}_{level}"
            req = pool[: max(1, len(pool) - 2 * level)]
            fb = f"b{ch}_{level + 1}" if level < 3 else "stop"
            lines.append(f'{name} = {{ requires = {req!r}, fallback = "{fb}" }}'.replace("'", '"'))
            names.append(name)
    used = {c for line in lines if "requires" in line for c in cids if f'"{c}"' in line}
    rest = [c for c in cids if c not in used]
    for i in range(0, len(rest), 3):
        lines.append(f'extra{i} = {{ requires = {rest[i:i + 3]!r}, fallback = "stop" }}'
                     .replace("'", '"'))
    for k in range(n_pairs):                      # unreachable: a minimal core of two
        req = rnd.sample(cids, 3) + [f"lo{k}", f"hi{k}"]
        lines.append(f'conflict{k} = {{ requires = {req!r}, fallback = "stop" }}'.replace("'", '"'))
    lines.append('stop = { requires = [], terminal = true }')
    lines += ["[policy]", f'nominal = "{names[0]}"']
    return "\n".join(lines) + "\n"


def timed(env: Envelope, incremental: bool) -> tuple[float, object]:
    t0 = time.perf_counter()
    r = check(env, incremental=incremental)
    return time.perf_counter() - t0, r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10,50,100,200")
    ap.add_argument("--naive-upto", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"{'constraints':>11} {'vars':>5} {'behaviours':>10} {'questions':>9} "
          f"{'check s':>9} {'growth':>7} {'naive s':>9} {'naive/incr':>10}  findings")
    prev = None
    worst = 0.0
    for n in sizes:
        nv = SIZES.get(n, min(50, max(20, n // 4)))
        env = Envelope(load_text(generate(n, nv, args.seed), f"bench-{n}.toml"))
        t, r = timed(env, True)
        growth = ""
        if prev is not None:
            growth = f"n^{math.log(t / prev[1]) / math.log(n / prev[0]):.2f}"
        naive = ratio = ""
        if n <= args.naive_upto:
            tn, rn = timed(env, False)
            same = [f.to_json()["check"] for f in rn.findings] == [f.to_json()["check"] for f in r.findings]
            naive, ratio = f"{tn:9.2f}", f"{tn / t:9.1f}x" + ("" if same else " (DIFFERENT)")
        kinds = {}
        for f in r.findings:
            kinds[f.check] = kinds.get(f.check, 0) + 1
        print(f"{n:>11} {nv:>5} {len(env.spec.behaviours):>10} {r.questions:>9} {t:>9.2f} "
              f"{growth:>7} {naive:>9} {ratio:>10}  "
              + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())))
        if n == 100:
            worst = t
        prev = (n, t)
    if 100 in sizes:
        print(f"target: 100 constraints within 30 s -> {'met' if worst <= 30 else 'MISSED'} ({worst:.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
