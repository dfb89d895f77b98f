"""Dialogue latency from a recorded trace, and locating a time in a 1,000,000-tick trace.

    python benchmarks/bench_dialogue.py [--ticks 1000000] [--turns 200]

1. Answer latency in-process (Session.ask over the simulated forklift trace), per intent;
   the what-if turn includes the certified counterfactual and is reported separately.
   Target: <= 5 ms per why / why-not turn.
2. `Trace.at(t)` (bisection on byte offsets) on a generated trace of --ticks records,
   side by side with a naive linear scan in the same run. Target: <= 50 ms."""
from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))

import certexplain                                         # noqa: E402
from certexplain.dialogue import Session, TraceTimeline, load_scenario, simulate  # noqa: E402
from certexplain.trace import TraceWriter, open_trace      # noqa: E402


def ms(xs):
    xs = sorted(xs)
    return f"median {statistics.median(xs) * 1e3:7.3f} ms  p95 {xs[int(0.95 * (len(xs) - 1))] * 1e3:7.3f} ms"


def bench_turns(env, tmp: Path, n: int) -> None:
    trace = tmp / "forklift.jsonl"
    simulate(env, load_scenario(ROOT / "scenarios" / "forklift_occlusion.toml"), trace)
    s = Session(env, TraceTimeline(trace, env), t=17)
    s.ask("Why did you stop?")                              # warm caches (lexicon, compiled evaluators)
    cases = {"why (worker)": ("Why did you stop?", "worker"),
             "why (engineer)": ("Why did you stop?", "engineer"),
             "why-not": ("Why didn't you continue lifting?", "worker"),
             "clarify": ("Was it the forklift near the column?", "worker"),
             "status": ("What are you doing?", "worker")}
    print(f"answer latency over the recorded forklift trace ({n} turns each, in-process):")
    for name, (text, role) in cases.items():
        times = []
        for i in range(n):
            s.memory.forget()                    # a fresh first-level turn each time
            s.at(random.choice([15.0, 17.0, 18.0, 19.0, 20.0]))
            t0 = time.perf_counter()
            s.ask(text, role=role)
            times.append(time.perf_counter() - t0)
        print(f"  {name:16s} {ms(times)}   (target <= 5 ms)" if name.startswith("why") else f"  {name:16s} {ms(times)}")
    s.cores = True                                          # as `ask`/`chat` run: with blocking cores
    times = []
    for i in range(n):
        s.memory.forget()
        s.at(random.choice([15.0, 17.0, 18.0, 19.0, 20.0]))
        t0 = time.perf_counter()
        s.ask("Why didn't you continue lifting?")
        times.append(time.perf_counter() - t0)
    print(f"  {'why-not + cores':16s} {ms(times)}   (with the z3 blocking cores, as ask/chat answer)")
    times = []
    for i in range(max(5, n // 20)):
        s.memory.forget()
        s.at(19.0)
        t0 = time.perf_counter()
        s.ask("What if I guide you past it manually?")
        times.append(time.perf_counter() - t0)
    print(f"  {'what-if + cf':16s} {ms(times)}   (includes the certified counterfactual)")


def bench_locate(env, tmp: Path, ticks: int, probes: int = 50) -> None:
    path = tmp / "big.jsonl"
    d = env.decide({"human.x": 5.0, "human.y": -3.0, "human.side": "right", "human.guiding": False,
                    "robot.x": 0.0, "robot.y": 0.0, "robot.speed": 1.0, "robot.load": 450.0,
                    "env.visibility": 0.9, "env.occluder": "none", "env.occluder_zone": "none",
                    "env.occluder_near": "none"})
    t0 = time.perf_counter()
    with TraceWriter(path, env) as w:
        for i in range(ticks):
            w.append(d, i * 0.01)
    print(f"\nlocating a time in a {ticks:,}-tick trace ({path.stat().st_size / 1e6:.0f} MB, "
          f"written in {time.perf_counter() - t0:.1f} s):")
    tr = open_trace(path, env)
    targets = [random.uniform(0, ticks * 0.01) for _ in range(probes)]
    fast = []
    for t in targets:
        t0 = time.perf_counter()
        rec = tr.at(t)
        fast.append(time.perf_counter() - t0)
        assert rec is not None and rec["t"] <= t < rec["t"] + 0.0100001
    slow = []
    for t in targets[:3]:
        t0 = time.perf_counter()
        best = None
        with open(path, "rb") as f:
            f.readline()
            for line in f:
                rec = json.loads(line)
                if rec["t"] > t:
                    break
                best = rec
        slow.append(time.perf_counter() - t0)
        assert best == tr.at(t)
    print(f"  Trace.at (bisection)  {ms(fast)}   (target <= 50 ms)")
    print(f"  naive linear scan     {ms(slow)}   (3 probes)")
    print(f"  ratio (median)        {statistics.median(slow) / statistics.median(fast):,.0f}x")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=1_000_000)
    ap.add_argument("--turns", type=int, default=200)
    args = ap.parse_args()
    random.seed(5)
    env = certexplain.load(ROOT / "specs" / "construction.toml")
    with tempfile.TemporaryDirectory() as d:
        bench_turns(env, Path(d), args.turns)
        bench_locate(env, Path(d), args.ticks)


if __name__ == "__main__":
    main()
