"""`certexplain COMMAND ...`: exit 0 success, 1 negative verdict, 2 bad input (contract §4)."""
from __future__ import annotations

import argparse
import importlib
import json
import sys

from .errors import CertexplainError

# command name -> module under certexplain.commands (each has `register(sub)` and `run(args)`)
COMMANDS = {
    "decide": "decide",
    "why": "explain_cmds",
    "why-not": "explain_cmds",
    "what-if": "explain_cmds",
    "counterfactual": "explain_cmds",
    "check": "verify_cmds",
    "prove": "verify_cmds",
    "simulate": "dialogue_cmds",
    "ask": "dialogue_cmds",
    "chat": "dialogue_cmds",
    "demo": "dialogue_cmds",
    "plot": "dialogue_cmds",
    "ingest": "fleet_cmds",
    "replay": "fleet_cmds",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):            # argparse's own exit code is 2 already; keep it terse
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="certexplain", description="Robot safety envelopes that explain themselves.")
    p.add_argument("--version", action="version", version="certexplain 0.1.0")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    registered = set()
    for name, module in COMMANDS.items():
        if module in registered:
            continue
        try:
            mod = importlib.import_module(f"certexplain.commands.{module}")
        except ModuleNotFoundError as e:
            if e.name == f"certexplain.commands.{module}":
                continue                 # that part of the tool is not installed
            raise
        mod.register(sub)
        registered.add(module)
    return p


def emit(args, payload: dict, text: str) -> None:
    """Print the JSON object with --json, else the readable text."""
    if getattr(args, "json", False):
        print(json.dumps(payload, indent=None, default=str))
    else:
        print(text)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help()
        return 2
    try:
        return int(args.run(args) or 0)
    except CertexplainError as e:
        print(f"certexplain {args.command}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
