"""Certified counterfactuals vs one uncertified HiGHS solve, side by side in one run (issue 8).

Random linear envelopes with disjunctions (tests/milp_oracle.py), l1 / linf / l0: for each
question, certexplain's certified answer (HiGHS candidate, z3 lower-bound proof, printed
state re-checked by the runtime and in exact arithmetic) and one solve of an independent
hand-written MILP of the same question. Prints the medians, their ratio and the agreement.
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


def run(metric: str, n: int, seed: int) -> tuple[list[float], list[float], int, int]:
    rng = random.Random(seed)
    ours, peer, agree, total = [], [], 0, 0
    while total < n:
        case = random_case(rng)
        if permitted_now(case):
            continue
        env = Envelope(load_text(case.toml(), "bench.toml"))
        state = case.state_dict()
        env.counterfactual(state, "go", metric=metric)          # warm the compiled evaluators
        t0 = time.perf_counter()
        ans = env.counterfactual(state, "go", metric=metric)
        ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        status, want = oracle(case, metric)
        peer.append(time.perf_counter() - t0)
        total += 1
        if status == "infeasible":
            agree += ans.status == "infeasible"
        elif ans.status == "optimal":
            got = ans.cost
            ref = want[0] if metric == "l0" else want
            agree += abs(got - ref) <= 2 * (1e-6 + 1e-4 * abs(ref)) + 1e-9
    return ours, peer, agree, total


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 150
    print(f"{'metric':6} {'questions':>9} {'certified ms':>13} {'HiGHS ms':>9} {'ratio':>6} {'agree':>7}")
    for i, metric in enumerate(("l1", "linf", "l0")):
        ours, peer, agree, total = run(metric, n, 100 + i)
        mo, mp = statistics.median(ours) * 1e3, statistics.median(peer) * 1e3
        print(f"{metric:6} {total:9d} {mo:13.2f} {mp:9.2f} {mo / mp:6.2f} {agree / total:7.1%}")


if __name__ == "__main__":
    main()
