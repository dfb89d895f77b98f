"""Certified counterfactuals vs one uncertified HiGHS solve, side by side in one run (issue 23).

Random linear envelopes with disjunctions (tests/milp_oracle.py), l1 / linf / l0: for each
question, certexplain's certified answer (HiGHS candidate, exact lower-bound proof within
1e-9 relative, printed state re-checked by the runtime, the controller's float64 search where
exact reals find nothing) and one solve of an independent hand-written MILP of the same
question. Prints, per metric and for the infeasible questions (all metrics together), the
medians, their ratio and the agreement with the independent model: the same status, and for
an optimum the same cost within 1e-9 relative (+1e-8 for the oracle's float tolerances).
Target: certified median <= 2x one uncertified HiGHS solve; agreement 100%.

Run: python benchmarks/bench_counterfactual.py [N per metric, default 150]
"""
from __future__ import annotations

import random
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from certexplain import Envelope  # noqa: E402
from certexplain.loader import load_text  # noqa: E402
from milp_oracle import oracle, permitted_now, random_case  # noqa: E402


def agrees(ans, status: str, want, metric: str) -> bool:
    """The certified answer and the independent model's agree."""
    if status == "infeasible":
        return ans.status == "infeasible"
    if ans.status != "optimal":
        return False
    ref = want[0] if metric == "l0" else want
    return abs(ans.cost - ref) <= 1e-9 * abs(ref) + 1e-8


def run(metric: str, n: int, seed: int) -> dict[str, tuple[list[float], list[float], int]]:
    """{"feasible" | "infeasible": (certified seconds, HiGHS seconds, agreeing)}."""
    rng = random.Random(seed)
    out = {"feasible": ([], [], 0), "infeasible": ([], [], 0)}
    total = 0
    while total < n:
        case = random_case(rng)
        if permitted_now(case):
            continue
        env = Envelope(load_text(case.toml(), "bench.toml"))
        state = case.state_dict()
        env.counterfactual(state, "go", metric=metric)          # warm the compiled evaluators
        t0 = time.perf_counter()
        ans = env.counterfactual(state, "go", metric=metric)
        ours = time.perf_counter() - t0
        t0 = time.perf_counter()
        status, want = oracle(case, metric)
        peer = time.perf_counter() - t0
        total += 1
        kind = "infeasible" if status == "infeasible" else "feasible"
        a, b, k = out[kind]
        a.append(ours)
        b.append(peer)
        out[kind] = (a, b, k + agrees(ans, status, want, metric))
    return out


def _row(name: str, ours: list[float], peer: list[float], agree: int) -> str:
    if not ours:
        return f"{name:10} {0:9d}"
    mo, mp = statistics.median(ours) * 1e3, statistics.median(peer) * 1e3
    return (f"{name:10} {len(ours):9d} {mo:13.2f} {mp:9.2f} {mo / mp:6.2f} "
            f"{agree / len(ours):7.1%}")


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 150
    print(f"{'questions':10} {'count':>9} {'certified ms':>13} {'HiGHS ms':>9} {'ratio':>6} {'agree':>7}")
    infeasible = ([], [], 0)
    for i, metric in enumerate(("l1", "linf", "l0")):
        got = run(metric, n, 100 + i)
        print(_row(metric, *got["feasible"]))
        a, b, k = got["infeasible"]
        infeasible = (infeasible[0] + a, infeasible[1] + b, infeasible[2] + k)
    print(_row("infeasible", *infeasible))


if __name__ == "__main__":
    main()
