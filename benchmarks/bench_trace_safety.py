"""What checking traces costs: reading with every record validated (and the served ones
re-decided) side by side with plain json.loads of the same lines, and writing with the
writer's lock and atomic rename side by side with a bare open-and-append, in one run.

    python benchmarks/bench_trace_safety.py [--records 200000]

1. Iterating a trace: `Trace.__iter__` (shape check per record) vs `json.loads` per line.
2. `latest_with` over the whole trace (the dialogue's worst case, 200,000 records looked
   back through, each re-decided from its state) vs a raw reverse scan matching the
   recorded behaviour.
3. Opening a writer (lock, checks, temporary file, rename on close) vs `open(path, "a")`."""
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
from certexplain.trace import TraceWriter, open_trace      # noqa: E402

BASE = {"human.x": 4.0, "human.y": 0.0, "human.side": "front", "human.guiding": False,
        "robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.8, "robot.load": 350.0,
        "env.visibility": 0.9, "env.occluder": "none", "env.occluder_zone": "none",
        "env.occluder_near": "none"}


def timed(fn, repeat=3):
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--records", type=int, default=200_000)
    args = ap.parse_args()
    env = certexplain.load(ROOT / "specs" / "construction.toml")
    rng = random.Random(3)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "t.jsonl"
        with TraceWriter(path, env) as w:
            for i in range(args.records):
                s = dict(BASE, **{"env.visibility": rng.uniform(0.45, 1.0), "human.x": rng.uniform(2, 9)})
                w.append(env.decide(s), t=i * 0.1)
        n = args.records
        tr = open_trace(path, env)

        def raw_iter():
            with open(path, "rb") as f:
                f.readline()
                for line in f:
                    json.loads(line)

        ours, base = timed(lambda: sum(1 for _ in tr)), timed(raw_iter)
        print(f"iterating {n:,} records ({path.stat().st_size / 1e6:.0f} MB):")
        print(f"  Trace (validated)      {n / ours:>12,.0f} records/s")
        print(f"  json.loads per line    {n / base:>12,.0f} records/s   ratio {ours / base:.2f}x")

        def raw_latest():
            with open(path, "rb") as f:
                lines = f.read().splitlines()
            for line in reversed(lines[1:]):
                if json.loads(line).get("behaviour") == "manual_follow":
                    return line
            return None

        ours = timed(lambda: tr.latest_with("manual_follow", 1e9, limit=n), repeat=1)
        base = timed(raw_latest, repeat=1)
        print(f"latest_with over all {n:,} records (no match: the worst case):")
        print(f"  re-decided             {ours * 1e3:>10.0f} ms")
        print(f"  raw reverse scan       {base * 1e3:>10.0f} ms   ratio {ours / base:.1f}x")
        t = sorted(rng.uniform(0, n * 0.1) for _ in range(200))
        ours = timed(lambda: [tr.at(x) for x in t]) / len(t)
        print(f"Trace.at, re-decided     {ours * 1e3:>10.2f} ms per call")

        other = Path(d) / "w.jsonl"

        def writer():
            with TraceWriter(other, env, replace=True) as w:
                w.append(env.decide(BASE), t=0.0)

        def bare():
            with open(other, "a") as f:
                f.write("{}\n")
                f.flush()

        ours, base = timed(writer, repeat=50), timed(bare, repeat=50)
        print("opening, writing one record and closing a trace:")
        print(f"  TraceWriter(replace)   {ours * 1e3:>10.2f} ms   (lock, checks, fsync, rename)")
        print(f"  open/append/close      {base * 1e3:>10.2f} ms   ratio {ours / base:.0f}x")


if __name__ == "__main__":
    main()
