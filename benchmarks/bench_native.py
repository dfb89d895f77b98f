"""The native controller, side by side (issue 22, docs/native.md).

1. The C step in a C loop (ns per tick) on the construction envelope (the exact copy in
   tests/envelopes, as bench_foundation), a run with memory;  target <= 300 ns.
2. `env.native().decide_batch` vs hand-written numpy on the warehouse envelope (enums, bools,
   squared distances), 200,000 states;  target: >= 2x faster.
3. `env.native().controller().step` from Python vs the Python controller;  target <= 0.5x.
4. Agreement: native decide_batch vs the Python batch, float64 bit patterns, on --states
   rows per spec (default 10^6; the issue's figure is --states 10000000).

Run: python benchmarks/bench_native.py [--states N]
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import certexplain
from certexplain.native import export, source

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests"))
from bench_foundation import best_of, hand_warehouse_batch, states, warehouse_states  # noqa: E402
from test_native_agree import SPECS, columns  # noqa: E402

from certexplain.native.hostile import Hostile  # noqa: E402

CONSTRUCTION = ROOT / "tests" / "envelopes" / "construction.toml"


def c_loop(env, ticks: int = 2_000_000, distinct: int = 1024) -> float:
    """ns per tick of <name>_step in a C loop over `distinct` prepared readings (t += 0.1)."""
    cc = shutil.which("cc")
    header, src, lay = source(env)
    nat = env.native()
    h = Hostile(env, seed=9, bad=0.0)
    rows = []
    for _ in range(distinct):
        nat.fill(h.state())
        rows.append(bytes(nat._rbuf))
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        export(env, folder)
        blob = b"".join(rows)
        (folder / "rows.bin").write_bytes(blob)
        n = lay.name
        main = f"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <string.h>
#include <time.h>
#include "{n}.h"
static {n}_readings rows[{distinct}];
int main(void) {{
    FILE *f = fopen("{folder / 'rows.bin'}", "rb");
    {n}_memory m; {n}_decision d; long k; double sum = 0.0; struct timespec a, b;
    if (f == 0 || fread(rows, sizeof rows, 1, f) != 1) {{ return 1; }}
    fclose(f);
    {n}_init(&m);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < {ticks}L; k++) {{
        {n}_readings *r = &rows[k % {distinct}];
        {"r->t = 0.1 * (double)k; r->t_ok = 1;" if lay.timed else ""}
        {n}_step(r, -1, &m, &d);
        sum += (double)d.behaviour;
    }}
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.3f %f\\n", ((double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec)) / {ticks}.0, sum);
    return 0;
}}
"""
        (folder / "main.c").write_text(main)
        subprocess.run([cc, "-std=c99", "-O2", "-ffp-contract=off", "-I", d, str(folder / "main.c"),
                        str(folder / f"{n}.c"), "-o", str(folder / "main"), "-lm"], check=True)
        best = min(float(subprocess.run([str(folder / "main")], capture_output=True, text=True,
                                        check=True).stdout.split()[0]) for _ in range(3))
    return best


def agreement(n: int, chunk: int = 200_000) -> None:
    for path in SPECS:
        env = certexplain.load(ROOT / path)
        nat = env.native()
        h = Hostile(env, seed=31)
        done, t0 = 0, time.perf_counter()
        while done < n:
            k = min(chunk, n - done)
            base = columns(env, [h.state() for _ in range(min(k, 20_000))])
            reps = -(-k // len(next(iter(base.values()))))
            cols = {c: np.concatenate([v] * reps)[:k] for c, v in base.items()}
            for i, (c, v) in enumerate(cols.items()):       # rows differ beyond the drawn ones
                if v.dtype.kind == "f" and v.ndim == 1:
                    cols[c] = np.where(np.arange(k) % 7 == i % 7, v, np.roll(v, i + 1))
            want, got = env.decide_batch(cols), nat.decide_batch(cols)
            assert np.array_equal(want.behaviour, got.behaviour), path
            for cid in want.margins:
                assert np.array_equal(np.asarray(want.margins[cid], dtype=float).view(np.uint64),
                                      got.margins[cid].view(np.uint64)), (path, cid)
            done += k
        print(f"  agree bit for bit  {path:38s} {n:>10,d} rows  ({time.perf_counter() - t0:5.1f} s)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--states", type=int, default=1_000_000)
    args = ap.parse_args()
    env = certexplain.load(CONSTRUCTION)
    ns = c_loop(env)
    print(f"C step in a C loop (construction, with memory)   {ns:8.1f} ns/tick   (target <= 300 ns)")

    from bench_foundation import WAREHOUSE
    nat_w = WAREHOUSE.native()
    big = warehouse_states(200_000, seed=4)
    want = hand_warehouse_batch(big)[0]
    assert (nat_w.decide_batch(big).behaviour == want).all()
    t_nat = best_of(lambda: nat_w.decide_batch(big), 3)
    t_hand = best_of(lambda: hand_warehouse_batch(big), 3)
    t_py = best_of(lambda: WAREHOUSE.decide_batch(big), 3)
    print(f"decide_batch warehouse (200,000)  native {t_nat * 1e3:7.1f} ms   hand-written numpy "
          f"{t_hand * 1e3:7.1f} ms ({t_hand / t_nat:4.2f}x faster)   Python batch {t_py * 1e3:7.1f} ms   (target >= 2x)")

    cols = states(2000)
    dicts = [{k: v[i].item() for k, v in cols.items()} for i in range(2000)]
    run = [{**s, "t": 0.1 * i} for i, s in enumerate(dicts)]
    nat = env.native()

    def py_run():
        ctl = env.controller()
        for s in run:
            ctl.step(s)

    def c_run():
        ctl = nat.controller()
        for s in run:
            ctl.step(s)
    a, b = env.controller(), nat.controller()
    for s in run:
        assert a.step(s).values == b.step(s).values
    t_py = best_of(py_run) / len(run)
    t_c = best_of(c_run) / len(run)
    print(f"controller().step from Python      native {t_c * 1e6:6.2f} us   Python {t_py * 1e6:6.2f} us"
          f"   ratio {t_c / t_py:4.2f}x   (target <= 0.5x)")
    t_pd = best_of(lambda: [env.decide(s) for s in dicts]) / len(dicts)
    t_cd = best_of(lambda: [nat.decide(s) for s in dicts]) / len(dicts)
    print(f"decide from Python                 native {t_cd * 1e6:6.2f} us   Python {t_pd * 1e6:6.2f} us"
          f"   ratio {t_cd / t_pd:4.2f}x")
    agreement(args.states)


if __name__ == "__main__":
    main()
