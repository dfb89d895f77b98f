"""`certexplain ingest SPEC BAG --map MAPPING.toml --trace OUT` and
`certexplain replay SPEC TRACE... [--scheduler ADDRESS] [--explain N]`."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..cli import emit
from .common import add_spec, envelope, fmt, table


def _count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected 0 or more, got {n}")
    return n


def register(sub) -> None:
    p = sub.add_parser("ingest", help="decide every tick of a ROS bag into a trace (sample-and-hold)")
    add_spec(p)
    p.add_argument("bag", metavar="BAG", help="ROS 2 bag (directory, .mcap or .db3) or ROS 1 .bag")
    p.add_argument("--map", required=True, metavar="MAPPING", help="mapping of topics to variables (TOML)")
    p.add_argument("--trace", required=True, metavar="OUT",
                   help="trace to write: JSON Lines, columnar when it ends in .parquet, MCAP when .mcap")
    p.set_defaults(run=run_ingest)

    p = sub.add_parser("replay", help="re-decide recorded traces under SPEC: which decisions change")
    add_spec(p)
    p.add_argument("traces", nargs="+", metavar="TRACE", help="traces (.jsonl, .parquet or .mcap)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on the Dask cluster at ADDRESS (tcp://host:8786); default: here, all cores")
    p.add_argument("--explain", type=_count, default=0, metavar="N",
                   help="say why for each of the first N changed decisions")
    p.set_defaults(run=run_replay)


def run_ingest(args) -> int:
    from ..fleet.ingest import ingest
    from ..fleet.mapping import load_mapping
    env = envelope(args)
    mapping = load_mapping(args.map, env.spec)
    r = ingest(env, args.bag, mapping, args.trace)
    emit(args, r.to_json(), _ingest_text(args, mapping, r))
    return 0


def _ingest_text(args, mapping, r) -> str:
    lines = [f"ingested {args.bag}: {r.messages} messages over {r.duration:.3f} s -> "
             f"{r.ticks} ticks at {mapping.rate:g} Hz (max_age {mapping.max_age:g} s)"]
    lines += [f"  {topic}: {n} messages" + (f" ({r.unreadable[topic]} unreadable)" if topic in r.unreadable else "")
              for topic, n in r.topics.items()]
    lines.append("decisions: " + ", ".join(f"{b} {n}" for b, n in r.decisions.most_common()))
    stale = {v: n for v, n in r.stale.items() if n}
    if stale:
        lines.append("stale or absent readings, missing (fail-safe) at: "
                     + ", ".join(f"{v} {n} tick{'s' if n != 1 else ''}" for v, n in stale.items()))
    if r.unmapped:
        lines.append("not mapped, missing (fail-safe) at every tick: " + ", ".join(r.unmapped))
    lines.append(f"trace: {r.trace}")
    return "\n".join(lines)


class _Bar:
    """A tqdm bar over slices on a terminal's stderr; nothing otherwise."""

    def __init__(self, enabled: bool):
        self.bar = None
        self.enabled = enabled
        self.ticks = 0

    def total(self, n: int) -> None:
        if not self.enabled or n < 2:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            return
        self.bar = tqdm(total=n, unit="slice", desc="replay", file=sys.stderr, leave=False)

    def __call__(self, ticks: int) -> None:
        self.ticks += ticks
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(ticks=f"{self.ticks:,}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_replay(args) -> int:
    from ..fleet.replay import replay
    env = envelope(args)
    bar = _Bar(enabled=not args.json and sys.stderr.isatty())
    text = Path(args.spec).read_text(encoding="utf-8") if args.scheduler else None
    try:
        r = replay(env, args.traces, scheduler=args.scheduler, explain=args.explain,
                   spec_text=text, spec_name=str(args.spec), progress=bar)
    finally:
        bar.close()
    emit(args, r.to_json(), _replay_text(env, r))
    if not args.json:
        for w in r.warnings:
            print(f"warning: {w}", file=sys.stderr)
    return 0


SHOWN = 20


def _replay_text(env, r) -> str:
    lines = [f"replayed {r.ticks:,} ticks of {len(r.traces)} trace(s) under {env.id} {env.version} "
             f"(digest {env.digest[:12]}): {len(r.changes):,} decision(s) change"]
    if r.changes:
        eps = r.episodes()
        rows = [[Path(e["trace"]).name, fmt(e["from"]) if e["ticks"] == 1 else f"{fmt(e['from'])} - {fmt(e['to'])}",
                 f"{e['ticks']:,}", f"{e['recorded']} -> {e['now']}", ", ".join(e["binding"]) or "-"]
                for e in eps[:SHOWN]]
        lines += ["", table(rows, ["trace", "t", "ticks", "recorded -> now", "binding"])]
        if len(eps) > SHOWN:
            lines.append(f"... and {len(eps) - SHOWN:,} more runs of changes (--json lists every tick)")
        for c in r.changes:
            if "why" in c:
                lines.append(f"\nwhy {c['now']} at t = {fmt(c['t'])} ({Path(c['trace']).name}): {c['why']['text']}")
    counts = [[c, f"{n:,}"] for c, n in r.binding_counts.items() if n]
    if counts:
        lines += ["", table(counts, ["binding constraint", "ticks"])]
    mins = [[c, fmt(m["margin"]) if m["margin"] is not None else "-",
             f"{Path(m['trace']).name} t = {fmt(m['t'])}" if m["trace"] else "-",
             f"{r.undefined.get(c, 0):,}"] for c, m in r.min_margins.items()]
    lines += ["", table(mins, ["constraint", "min margin", "where", "undefined (fail-safe) ticks"])]
    if r.ignored:
        lines.append(f"\nrecorded variables {env.id} does not have (ignored): {', '.join(r.ignored)}")
    return "\n".join(lines)
