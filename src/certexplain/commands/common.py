"""Helpers the commands share: loading, state files, tables."""
from __future__ import annotations

import argparse

from ..envelope import Envelope, load
from ..state import read_state_file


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
