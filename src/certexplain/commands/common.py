"""Helpers the commands share: loading, state files, tables."""
from __future__ import annotations

import argparse
import math

from ..envelope import Envelope, load
from ..state import read_state_file


MAX_TIMEOUT = 1e6                  # seconds; solvers take their budget in 32-bit milliseconds


def seconds(text: str) -> float:
    """A --timeout value: a positive, finite number of seconds, at most MAX_TIMEOUT."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and 0 < value <= MAX_TIMEOUT):
        raise argparse.ArgumentTypeError(f"expected a positive, finite number of seconds "
                                         f"(at most {MAX_TIMEOUT:g}), got {text!r}")
    return value


def add_timeout(p: argparse.ArgumentParser, default: float, help: str) -> None:
    p.add_argument("--timeout", type=seconds, default=default, metavar="S", help=help)


def add_spec(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", metavar="SPEC", help="envelope spec (TOML)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def add_state(p: argparse.ArgumentParser, required: bool = True, trace: bool = False) -> None:
    if not trace:
        p.add_argument("--state", metavar="FILE", required=required,
                       help="state (JSON object); - reads it from standard input")
        return
    g = p.add_mutually_exclusive_group(required=required)
    g.add_argument("--state", metavar="FILE", help="state (JSON object); - reads it from standard input")
    g.add_argument("--trace", metavar="FILE", help="a recorded decision trace: explain the tick at --at")
    p.add_argument("--at", type=float, metavar="T", help="with --trace: the time (default: the last tick)")


def envelope(args) -> Envelope:
    return load(args.spec)


def state(args, env: Envelope) -> dict:
    """The state to judge: a state file, or (`--trace FILE [--at T]`) the recorded tick in
    force at T, with the memory it read (a request it was under is kept in args.record)."""
    if getattr(args, "trace", None):
        from ..errors import QueryError
        from ..trace import open_trace
        tr = open_trace(args.trace, env)
        rec = tr.at(args.at) if args.at is not None else tr.last()
        if rec is None:
            raise QueryError(f"{args.trace}: no tick recorded at or before t = {args.at:g}"
                             if args.at is not None else f"{args.trace}: no decision recorded")
        args.record = rec
        return rec["state"]
    if getattr(args, "at", None) is not None:
        from ..errors import QueryError
        raise QueryError("--at applies to --trace only")
    args.record = None
    if getattr(env, "temporal", None) is not None:       # a state may carry t and memory
        from ..state import MAX_STATE_BYTES, parse_json
        import sys
        if args.state == "-":
            raw = getattr(sys.stdin, "buffer", sys.stdin).read(MAX_STATE_BYTES + 1)
            where = "<stdin>"
        else:
            try:
                with open(args.state, "rb") as f:
                    raw = f.read(MAX_STATE_BYTES + 1)
            except OSError as e:
                from ..errors import StateError
                raise StateError(f"{args.state}: cannot read state: {e.strerror or e}") from None
            where = args.state
        from ..errors import StateError
        if len(raw) > MAX_STATE_BYTES:
            raise StateError(f"{where}: larger than {MAX_STATE_BYTES // 2**20} MiB: not a state")
        data = parse_json(raw, where)
        try:
            s, memory = env.split(data)
        except StateError as e:
            raise StateError(f"{where}: {e}") from None
        return {**s, "memory": memory} if memory is not None else s
    return read_state_file(args.state, env.spec)


def request_of(args) -> str | None:
    """--request, else the request the traced tick was under."""
    if getattr(args, "request", None) is not None:
        return args.request
    rec = getattr(args, "record", None)
    return rec.get("request") if rec else None


def fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    line = lambda r: "  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip()
    return "\n".join([line(header), line(["-" * w for w in widths])] + [line(r) for r in rows])
