"""Dialogue latency from a recorded trace, and locating a time in a 1,000,000-tick trace.

    python benchmarks/bench_dialogue.py [--ticks 1000000] [--turns 200]

1. Answer latency in-process (Session.ask over the simulated forklift and palletizing
   traces), per intent, beside the engine call the turn makes (env.why / env.why_not /
   env.what_if alone) and their ratio: what parsing, memory and words add. The what-if with
   the certified counterfactual is reported separately. Target: <= 5 ms per why / why-not turn.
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


# (label, question, role, the engine call a turn of that intent makes, for the baseline)
CASES = {
    "construction": ("scenarios/forklift_occlusion.toml", [15.0, 17.0, 18.0, 19.0, 20.0], [
        ("why (worker)", "Why did you stop?", "worker", lambda env, st: env.why(st, sufficient=False)),
        ("why (engineer)", "Why did you stop?", "engineer", lambda env, st: env.why(st, sufficient=False)),
        ("why-not", "Why didn't you continue lifting?", "worker", lambda env, st: env.why_not(st, "continue", cores=False)),
        ("clarify", "Was it the forklift near the column?", "worker", None),
        ("status", "What are you doing?", "worker", lambda env, st: env.decide(st)),
        ("status: how far", "How far am I?", "worker", lambda env, st: env.values(st)),
    ]),
    "palletizing": ("scenarios/palletizing_shift.toml", [12.0, 14.0, 16.0, 18.0, 20.0], [
        ("why (statement)", "Why did you stop?", "worker", lambda env, st: env.why(st, sufficient=False)),
        ("why-not", "Why can't you keep palletizing?", "worker", lambda env, st: env.why_not(st, "palletizing", cores=False)),
        ("clarify (bool)", "Was it the outfeed curtain?", "worker", None),
        ("what-if (bool)", "What if the outfeed curtain is clear?", "worker",
         lambda env, st: env.what_if(st, {"cell.outfeed_clear": True})),
        ("status: how far", "How far am I?", "worker", lambda env, st: env.values(st)),
    ]),
}


def _time(fn, n: int, setup=None) -> list[float]:
    out = []
    for _ in range(n):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def bench_turns(env, name: str, tmp: Path, n: int) -> None:
    scenario, times, cases = CASES[name]
    trace = tmp / f"{name}.jsonl"
    simulate(env, load_scenario(ROOT / scenario), trace)
    s = Session(env, TraceTimeline(trace, env), t=times[1])
    s.ask(cases[0][1])                                      # warm caches (lexicon, compiled evaluators)
    print(f"\nanswer latency over the recorded {name} trace ({n} turns each, in-process), beside the "
          "engine call alone:")
    print(f"  {'turn':20s} {'dialogue turn (words included)':38s} {'engine alone':>20s}   ratio")
    def fresh(at=None):
        s.memory.forget()                                   # a fresh first-level turn each time
        s.at(random.choice(times) if at is None else at)    # (locating the time is timed below)
    for label, text, role, engine in cases:
        dt = _time(lambda: s.ask(text, role=role), n, fresh)
        line = f"  {label:20s} {ms(dt)}"
        if engine is not None:
            states = [s.timeline.at(t)["state"] for t in times]
            base = _time(lambda: engine(env, random.choice(states)), n)
            line += f"   {statistics.median(base) * 1e3:7.3f} ms   {statistics.median(dt) / statistics.median(base):5.1f}x"
        print(line + ("   (target <= 5 ms)" if label.startswith("why") else ""))
    if name != "construction":
        return
    s.cores = True                                          # as `ask`/`chat` run: with blocking cores
    dt = _time(lambda: s.ask("Why didn't you continue lifting?"), n, fresh)
    print(f"  {'why-not + cores':20s} {ms(dt)}   (with the z3 blocking cores, as ask/chat answer)")
    dt = _time(lambda: s.ask("What if I guide you past it manually?"), max(5, n // 20), lambda: fresh(19.0))
    print(f"  {'what-if + cf':20s} {ms(dt)}   (includes the certified counterfactual)")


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
    pallet = certexplain.load(ROOT / "specs" / "palletizing.toml")
    with tempfile.TemporaryDirectory() as d:
        bench_turns(env, "construction", Path(d), args.turns)
        bench_turns(pallet, "palletizing", Path(d), args.turns)
        bench_locate(env, Path(d), args.ticks)


if __name__ == "__main__":
    main()
