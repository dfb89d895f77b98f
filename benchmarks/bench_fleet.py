"""Fleet benchmarks, measured side by side in one run (issue 12).

    python benchmarks/bench_fleet.py [--ticks 1000000] [--traces 4] [--bag-seconds 2000]
                                     [--data DIR] [--no-dask]

1. replay of a fleet's traces under specs/construction-v2.toml, from Parquet and from
   JSON Lines, beside the naive replay (json.loads per line, Envelope.decide per tick) and
   our own exact line-by-line reader; targets: >= 1,000,000 ticks/s from Parquet and
   >= 200,000 ticks/s from JSON Lines (this 2-core machine).
2. trace size: bytes a tick, Parquet beside JSON Lines; target: <= 100 bytes a tick.
3. ingest of a ROS 2 bag (MCAP, sqlite3) beside the baseline that deserializes every message
   with rosbags; target: >= 100,000 messages/s.
4. replay on a Dask LocalCluster of 1, 2 and 4 worker processes: the same answer as the local
   run, and the time it takes beside it.
5. replay under a spec with memory (one controller stepped through each recording) beside
   the batch path of a memoryless spec, from Parquet and JSON Lines.

The traces are generated once per --data directory (a random walk of the construction site,
stepped through one controller and written by the ordinary trace writers) and reused on later runs.
The machine is shared: the load average at the start is printed with the figures."""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

import certexplain                                                 # noqa: E402
from certexplain.fleet import columns as columns_mod               # noqa: E402
from certexplain.fleet.replay import replay                        # noqa: E402
from certexplain.trace import TraceWriter                          # noqa: E402

SPEC = ROOT / "specs" / "construction.toml"
CHANGED = ROOT / "specs" / "construction-v2.toml"          # a 2.0 m zone, visibility 0.7


def site(n: int, seed: int) -> list[dict]:
    """n states of a random walk over the site: a worker, the robot, visibility noise."""
    rng = np.random.default_rng(seed)

    def walk(step, lo, hi, start):
        return np.clip(start + np.cumsum(rng.normal(0, step, n)), lo, hi)
    hx, hy = walk(0.05, -30, 30, 5.0), walk(0.05, -30, 30, -3.0)
    rx, ry = walk(0.03, -30, 30, 0.0), walk(0.03, -30, 30, 0.0)
    speed = np.clip(np.abs(walk(0.02, 0, 2, 0.8)), 0, 2)
    vis = np.clip(walk(0.01, 0, 1, 0.8) + rng.normal(0, 0.005, n), 0, 1)
    side = rng.choice(["left", "right", "front", "back"], n)
    guiding = rng.random(n) < 0.05
    occ = np.where(vis < 0.5, "forklift", "none")
    cols = [hx.tolist(), hy.tolist(), side.tolist(), guiding.tolist(), rx.tolist(), ry.tolist(),
            speed.tolist(), vis.tolist(), occ.tolist()]
    out = []
    for a, b, c, d, e, f, g, h, i in zip(*cols):
        out.append({"human.x": a, "human.y": b, "human.side": c, "human.guiding": d, "robot.x": e,
                    "robot.y": f, "robot.speed": g, "robot.load": 450.0, "env.visibility": h,
                    "env.occluder": i, "env.occluder_zone": "none", "env.occluder_near": "none"})
    return out


def fleet(env, d: Path, ticks: int, traces: int) -> tuple[list[str], list[str]]:
    """The fleet's traces in both formats (generated once per data directory)."""
    stamp = d / f"fleet-{ticks}-{traces}-{env.digest[:12]}-stepped.done"
    jl = [str(d / f"robot{k}.jsonl") for k in range(traces)]
    pq = [str(d / f"robot{k}.parquet") for k in range(traces)]
    if stamp.exists():
        return jl, pq
    t0 = time.perf_counter()
    per = ticks // traces
    for k in range(traces):
        for p in (jl[k], pq[k]):
            if os.path.exists(p):
                os.remove(p)
        ctl = env.controller()                   # as the robot records: one controller stepped
        decisions = [ctl.step({**s, "t": round(i * 0.1, 9)}, request="manual_follow" if i % 1000 < 30 else None)
                     for i, s in enumerate(site(per, k))]
        for p in (jl[k], pq[k]):
            with TraceWriter(p, env) as w:
                for i, dec in enumerate(decisions):
                    w.append(dec, round(i * 0.1, 9))
    stamp.write_text("ok")
    print(f"(generated {ticks:,} ticks in {traces} traces of each format in {time.perf_counter() - t0:.0f} s)")
    return jl, pq


def timed(fn, repeat: int = 2):
    """((wall s, CPU s of this process) of the fastest of `repeat` runs, its result)."""
    best, out = (float("inf"), 0.0), None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        took = (time.perf_counter() - t0, time.process_time() - c0)
        best = min(best, took)
    return best, out


def naive_replay(env, paths: list[str], limit: int) -> tuple[int, int]:
    """json.loads per line and Envelope.decide per tick (the first `limit` ticks)."""
    n = changed = 0
    for p in paths:
        with open(p, "rb") as f:
            f.readline()
            for line in f:
                rec = json.loads(line)
                state = rec["state"]
                state.pop("t", None)                 # the memoryless spec reads no time
                if env.decide(state, request=rec["request"]).behaviour != rec["behaviour"]:
                    changed += 1
                n += 1
                if n >= limit:
                    return n, changed
    return n, changed


def stems(r: dict) -> dict:
    """An answer with each trace named by its stem (robot0), whatever its format or folder."""
    name = lambda p: p and Path(p).stem
    r = json.loads(json.dumps(r))
    for c in r["changes"] + r["episodes"]:
        c["trace"] = name(c["trace"])
    for m in r["min_margins"].values():
        m["trace"] = name(m["trace"])
    for x in r["recordings"]:
        x["trace"] = name(x["trace"])
    return r


def row(name: str, n: int, took: tuple[float, float], base: float | None = None,
        unit: str = "ticks") -> str:
    """n per second of wall time (the target's measure), n per CPU second of this process
    (what the code costs, whatever else the shared machine runs), ratio of wall rates."""
    wall, cpu = took
    rate = n / wall
    ratio = f"{rate / base:7.1f}x" if base else " " * 8
    return f"  {name:<46} {rate:>11,.0f} {unit}/s  {n / cpu:>11,.0f} /CPU-s {ratio}"


def bench_replay(env2, jl, pq, ticks):
    print("\n1. replay under the changed envelope (all cores, best of 2)")
    limit = min(ticks, 100_000)
    t_naive, (n_naive, _) = timed(lambda: naive_replay(env2, jl, limit), 1)
    base = n_naive / t_naive[0]
    t_pq, r_pq = timed(lambda: replay(env2, pq))
    t_jl, r_jl = timed(lambda: replay(env2, jl))
    real = columns_mod.have_pyarrow
    columns_mod.have_pyarrow = lambda: False
    try:
        t_ex, r_ex = timed(lambda: replay(env2, jl), 1)
    finally:
        columns_mod.have_pyarrow = real
    same = stems(r_pq.to_json()) == stems(r_jl.to_json()) == stems(r_ex.to_json())
    print(row(f"naive: json.loads + decide per tick ({n_naive:,})", n_naive, t_naive))
    print(row("JSON Lines, json.loads per line + decide_batch", r_ex.ticks, t_ex, base))
    print(row("JSON Lines, pyarrow reader + decide_batch", r_jl.ticks, t_jl, base) + "  target >= 200,000")
    print(row("Parquet + decide_batch", r_pq.ticks, t_pq, base) + "  target >= 1,000,000")
    print(f"  {r_pq.ticks:,} ticks, {len(r_pq.changes):,} decisions change; "
          f"the three answers identical: {same}")
    return r_pq


def bench_memory(env, env2, jl, pq, ticks):
    """Replay under a spec with memory (one controller stepped a recording) beside the batch
    path (a memoryless spec), both formats; the recording spec replayed changes nothing."""
    print("\n5. replay with memory (specs/construction.toml: one controller stepped through each "
          "trace, traces side by side) beside the batch path (construction-v2, no memory)")
    t_pm, r_pm = timed(lambda: replay(env, pq), 1)
    t_jm, r_jm = timed(lambda: replay(env, jl), 1)
    t_pb, r_pb = timed(lambda: replay(env2, pq), 1)
    print(row("Parquet, with memory: controller steps", r_pm.ticks, t_pm))
    print(row("JSON Lines, with memory: controller steps", r_jm.ticks, t_jm))
    print(row("Parquet, no memory: decide_batch", r_pb.ticks, t_pb, r_pm.ticks / t_pm[0]))
    print(f"  replayed under the spec that recorded them: {len(r_pm.changes)} "
          f"and {len(r_jm.changes)} decisions change (0 expected); answers identical: "
          f"{stems(r_pm.to_json()) == stems(r_jm.to_json())}")


def bench_size(jl, pq, ticks):
    print("\n2. trace size, construction envelope")
    bj = sum(os.path.getsize(p) for p in jl) / ticks
    bp = sum(os.path.getsize(p) for p in pq) / ticks
    print(f"  JSON Lines {bj:8.1f} bytes a tick")
    print(f"  Parquet    {bp:8.1f} bytes a tick   ({bj / bp:.1f}x smaller; target <= 100)")


MAPPING = """\
[ingest]
rate = 10.0
max_age = 0.5
[ingest.map]
"human.x" = { topic = "/worker/pose", field = "point.x" }
"human.y" = { topic = "/worker/pose", field = "point.y" }
"robot.x" = { topic = "/robot/odom", field = "pose.pose.position.x" }
"robot.speed" = { topic = "/robot/odom", field = "twist.twist.linear.x" }
"env.visibility" = { topic = "/perception/visibility", field = "data" }
"env.occluder" = { topic = "/perception/occluder", field = "data" }
[ingest.constant]
"robot.y" = 0.0
"robot.load" = 300.0
"env.occluder_zone" = "none"
"env.occluder_near" = "none"
"human.side" = "front"
"human.guiding" = false
"""


def make_bag(d: Path, kind: str, seconds: int) -> Path:
    from fleetbags import MS, odometry, point_stamped, scalar, store, write
    path = d / f"site-{kind}-{seconds}"
    if path.exists():
        return path
    ts = store()
    rng = np.random.default_rng(1)
    pose = [(i * 33 * MS, point_stamped(ts, 3 + 4 * float(np.sin(i / 300)), float(rng.normal(0, 0.3))))
            for i in range(seconds * 30)]
    odom = [(3 * MS + i * 20 * MS, odometry(ts, (i * 0.001) % 20, abs(float(np.sin(i / 900)))))
            for i in range(seconds * 50)]
    vis = [(7 * MS + i * 100 * MS, scalar(ts, "std_msgs/msg/Float64", float(np.clip(0.8 + 0.3 * np.sin(i / 200), 0, 1))))
           for i in range(seconds * 10)]
    occ = [(i * 1000 * MS, scalar(ts, "std_msgs/msg/String", "forklift" if (i // 30) % 4 == 0 else "none"))
           for i in range(seconds)]
    write(path, kind, {"/worker/pose": ("geometry_msgs/msg/PointStamped", pose),
                       "/robot/odom": ("nav_msgs/msg/Odometry", odom),
                       "/perception/visibility": ("std_msgs/msg/Float64", vis),
                       "/perception/occluder": ("std_msgs/msg/String", occ)})
    return path


def baseline_ingest(env, bag: Path, mapping, out: Path) -> int:
    """The same sample-and-hold and decisions, every message deserialized by rosbags."""
    from pathlib import Path as P

    from rosbags.highlevel import AnyReader

    from certexplain.fleet.ingest import tick_count, tick_time
    series = {}
    with AnyReader([P(bag)]) as r:
        start, end = r.start_time, r.end_time - 1
        for conn, stamp, raw in r.messages():
            msg = r.deserialize(raw, conn.msgtype)
            series.setdefault(conn.topic, []).append((stamp, msg))
    n = sum(len(v) for v in series.values())
    ticks = [tick_time(start, k, mapping.rate) for k in range(tick_count(start, end, mapping.rate))]
    t = np.array([x for x, _ in ticks])
    ns = np.array([y for _, y in ticks])
    held = {}
    for var, src in mapping.sources.items():
        msgs = series[src.topic]
        times = np.array([s for s, _ in msgs])
        idx = np.searchsorted(times, ns, side="right") - 1
        vals = []
        for k, i in enumerate(idx.tolist()):
            if i < 0 or ns[k] - times[i] > mapping.max_age * 1e9:
                vals.append(None)
                continue
            obj = msgs[i][1]
            for part in src.field.split("."):
                obj = getattr(obj, part)
            vals.append(obj)
        held[var] = vals
    ctl = env.controller()                           # one controller stepped, as ingest does
    timed_ = getattr(env, "temporal", None) is not None
    with TraceWriter(out, env) as w:
        for k, tk in enumerate(t.tolist()):
            state = dict(mapping.constants)
            for var, vals in held.items():
                if vals[k] is not None:
                    state[var] = vals[k]
            if timed_:
                state["t"] = tk
            w.append(ctl.step(state), tk)
    return n


def bench_ingest(env, d: Path, seconds: int):
    from certexplain.fleet.ingest import ingest
    from certexplain.fleet.mapping import load_mapping
    print(f"\n3. ingest of a {seconds} s bag (pose 30 Hz, odometry 50 Hz, visibility 10 Hz, occluder 1 Hz; 10 Hz ticks)")
    (d / "map.toml").write_text(MAPPING)
    mapping = load_mapping(d / "map.toml", env.spec)
    for kind in ("mcap", "sqlite3"):
        bag = make_bag(d, kind, seconds)
        outs = {}
        for name in ("base", "jsonl", "parquet"):
            outs[name] = d / f"ingest-{kind}-{name}.{'parquet' if name == 'parquet' else 'jsonl'}"
        def run(name):
            if outs[name].exists():
                outs[name].unlink()
            if name == "base":
                return baseline_ingest(env, bag, mapping, outs[name])
            return ingest(env, bag, mapping, outs[name]).messages
        t_b, n = timed(lambda: run("base"), 1)
        t_j, _ = timed(lambda: run("jsonl"))
        t_p, _ = timed(lambda: run("parquet"))
        same = _records(outs["base"]) == _records(outs["jsonl"]) == _records(outs["parquet"])
        print(row(f"{kind}: rosbags deserialize every message", n, t_b, unit="msgs"))
        print(row(f"{kind}: compiled field readers -> JSON Lines", n, t_j, n / t_b[0], unit="msgs")
              + "  target >= 100,000")
        print(row(f"{kind}: compiled field readers -> Parquet", n, t_p, n / t_b[0], unit="msgs"))
        print(f"  {n:,} messages; the three traces' decisions identical: {same}")


def _records(path):
    from certexplain.trace import open_trace
    return [(r["t"], r["behaviour"], tuple(sorted(r["state"].items()))) for r in open_trace(path)]


def bench_dask(env2, spec2: Path, pq, local):
    from distributed import Client, LocalCluster
    print("\n4. Dask LocalCluster (worker processes, 1 thread each), Parquet traces")
    want = local.to_json()
    (t_local, _), _ = timed(lambda: replay(env2, pq))
    print(f"  {'local threads, all cores':<24} {t_local:7.3f} s")
    text = spec2.read_text()
    for n in (1, 2, 4):
        t0 = time.perf_counter()
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None) as cluster, Client(cluster) as client:
            up = time.perf_counter() - t0
            replay(env2, pq, client=client, spec_text=text, spec_name=str(spec2))        # workers load the spec
            (t, _), got = timed(lambda: replay(env2, pq, client=client, spec_text=text, spec_name=str(spec2)))
        same = stems(got.to_json()) == stems(want)
        print(f"  {n} worker(s): {t:7.3f} s ({t / t_local:4.2f}x local; cluster start {up:.1f} s); "
              f"answer identical to local: {same}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=1_000_000)
    ap.add_argument("--traces", type=int, default=4)
    ap.add_argument("--bag-seconds", type=int, default=2000)
    ap.add_argument("--data", help="keep generated traces and bags here (reused on later runs)")
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    d = Path(args.data) if args.data else Path(tempfile.mkdtemp(prefix="certexplain-bench-fleet-"))
    d.mkdir(parents=True, exist_ok=True)
    print(f"bench_fleet: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start; data in {d}")
    try:
        env = certexplain.load(SPEC)
        spec2 = CHANGED
        env2 = certexplain.load(spec2)
        jl, pq = fleet(env, d, args.ticks, args.traces)
        local = bench_replay(env2, jl, pq, args.ticks)
        bench_size(jl, pq, args.ticks)
        bench_memory(env, env2, jl, pq, args.ticks)
        bench_ingest(env, d, args.bag_seconds)
        if not args.no_dask:
            bench_dask(env2, spec2, pq, local)
        print(f"\nload average at the end {os.getloadavg()[0]:.2f}")
    finally:
        if not args.data:
            shutil.rmtree(d, ignore_errors=True)


if __name__ == "__main__":
    main()
