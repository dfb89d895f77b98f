"""Discharging proof obligations in solver worker processes vs in the calling process.

    python benchmarks/bench_solvers.py [--repeat 3] [--timeout 2]

1. `prove` on the shipped envelopes (every obligation with z3 and cvc5): the worker
   processes (side by side, kept between obligations) against the same two solvers run
   one after the other in this process (how prove worked before). Same texts, same answers.
2. A hard obligation (tests/envelopes/sum_of_cubes.toml) with a small timeout: the wall
   clock of each way, against the timeout. cvc5's own per-query limit is loose there, so
   the baseline runs in a child process that is stopped at 10 times the timeout.
Prints the figures side by side with their ratio."""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))

import certexplain                                              # noqa: E402
from certexplain.verify import solver_worker, solvers          # noqa: E402
from certexplain.verify.prove import obligations               # noqa: E402


def in_process(text: str, timeout_ms: int) -> dict:
    return {s: solver_worker.SOLVE[s](text, timeout_ms, solvers.MEMORY_MB)["result"]
            for s in ("z3", "cvc5")}


def workers(text: str, timeout_ms: int) -> dict:
    return {s: r.result for s, r in solvers.run(("z3", "cvc5"), text, timeout_ms).items()}


def timed(fn, texts, timeout_ms, repeat):
    best, answers = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        answers = [fn(t, timeout_ms) for t in texts]
        best = min(best, time.perf_counter() - t0)
    return best, answers


BASELINE = """
import sys, time
sys.path.insert(0, {here!r})
import solver_worker
text = sys.stdin.read()
for s in ("z3", "cvc5"):
    print(s, solver_worker.SOLVE[s](text, {ms}, {mb})["result"], flush=True)
"""


def in_process_wall(text: str, timeout_ms: int, limit_s: float) -> tuple[float, str]:
    """The old way (both solvers in one process, one after the other), in a child process
    that is stopped after limit_s, so that the benchmark itself ends."""
    code = BASELINE.format(here=str(Path(solver_worker.__file__).parent), ms=timeout_ms,
                           mb=solvers.MEMORY_MB)
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-c", code], input=text, capture_output=True,
                           text=True, timeout=limit_s)
        return time.perf_counter() - t0, " ".join(p.stdout.split())
    except subprocess.TimeoutExpired as e:
        done = " ".join((e.stdout or b"").decode().split()) if isinstance(e.stdout, bytes) else \
            " ".join((e.stdout or "").split())
        return time.perf_counter() - t0, f"{done or 'no answer'}; still running, stopped at {limit_s:g} s"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=2.0)
    a = ap.parse_args()
    solvers.version("z3"), solvers.version("cvc5")           # start the workers
    print(f"{'envelope':32} {'obligations':>11} {'in-process s':>13} {'workers s':>10} {'ratio':>6}")
    for name in ("construction.toml", "paper_table2.toml"):
        env = certexplain.load(ROOT / "specs" / name, lenient=True)
        texts = [ob.smt2 for ob in obligations(env)]
        base, a1 = timed(in_process, texts, 10000, a.repeat)
        ours, a2 = timed(workers, texts, 10000, a.repeat)
        assert a1 == a2, (a1, a2)
        print(f"{env.id:32} {len(texts):>11} {base:>13.3f} {ours:>10.3f} {ours / base:>6.2f}",
              flush=True)
    env = certexplain.load(ROOT / "tests" / "envelopes" / "sum_of_cubes.toml")
    hard = next(ob.smt2 for ob in obligations(env) if ob.id == "never-33")
    ms = int(a.timeout * 1000)
    base_s, base_out = in_process_wall(hard, ms, 10 * a.timeout)
    t0 = time.perf_counter()
    ours_out = workers(hard, ms)
    ours_s = time.perf_counter() - t0
    print(f"\nhard obligation (sum of cubes), --timeout {a.timeout:g} s per solver:")
    print(f"  in one process, one after the other: {base_s:6.2f} s  ({base_out})")
    print(f"  workers, side by side:               {ours_s:6.2f} s  ({ours_out}); "
          f"{ours_s / a.timeout:.2f}x the timeout, {base_s / ours_s:.1f}x less than the baseline")


if __name__ == "__main__":
    main()
