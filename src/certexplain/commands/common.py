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


def add_state(p: argparse.ArgumentParser, required: bool = True) -> None:
    p.add_argument("--state", metavar="FILE", required=required,
                   help="state (JSON object); - reads it from standard input")


def envelope(args) -> Envelope:
    return load(args.spec)


def state(args, env: Envelope) -> dict:
    return read_state_file(args.state, env.spec)


def fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    line = lambda r: "  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip()
    return "\n".join([line(header), line(["-" * w for w in widths])] + [line(r) for r in rows])
