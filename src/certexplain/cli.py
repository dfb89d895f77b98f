"""`certexplain COMMAND ...`: exit 0 success, 1 negative verdict, 2 bad input (docs/spec.md)."""
from __future__ import annotations

import argparse
import importlib
import json
import sys

from .errors import CertexplainError, UsageError

# command name -> module under certexplain.commands (each has `register(sub)` and `run(args)`)
COMMANDS = {
    "decide": "decide",
    "why": "explain_cmds",
    "why-not": "explain_cmds",
    "what-if": "explain_cmds",
    "counterfactual": "explain_cmds",
    "check": "verify_cmds",
    "prove": "verify_cmds",
    "schema": "schema_cmd",
    "export": "export_cmd",
    "simulate": "dialogue_cmds",
    "ask": "dialogue_cmds",
    "chat": "dialogue_cmds",
    "demo": "dialogue_cmds",
    "plot": "dialogue_cmds",
    "ingest": "fleet_cmds",
    "replay": "fleet_cmds",
    "view": "view_cmd",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):            # main() prints it (as JSON under --json); exit 2
        raise UsageError(message, self.format_usage())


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
    """Print the JSON object with --json, else the readable text. A reader that went away
    (closed pipe) does not change the exit code the command returns; output that cannot
    be written (a full disk) is an error."""
    if sys.stdout is None:                   # started with stdout closed: nothing to print to
        return
    try:
        if getattr(args, "json", False):
            try:
                line = json.dumps(payload, indent=None, default=str, allow_nan=False)
            except ValueError:               # +-inf as "Infinity" / "-Infinity" (margins' encoding)
                line = json.dumps(_finite(payload), indent=None, default=str, allow_nan=False)
            print(line)
        else:
            print(text)
        sys.stdout.flush()
    except BrokenPipeError:
        _stdout_gone()
    except OSError as e:
        _stdout_gone()
        raise CertexplainError(f"cannot write the output: {e.strerror or e}") from None


def _finite(v):
    """A JSON payload with +inf / -inf as "Infinity" / "-Infinity" and NaN as null, so that
    what --json prints is JSON every parser reads (the encoding of margins everywhere)."""
    from .decision import margin_json
    if isinstance(v, float):
        return margin_json(v)
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    return v


def _stdout_gone() -> None:
    """Point stdout at /dev/null, so that nothing more (nor the exit's flush) fails."""
    import os
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError):
        pass


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    words = argv + [f"{a}={b}" for a, b in zip(argv, argv[1:])]
    as_json = any(w in ("--json", "--format=json", "--format=sarif") for w in words)
    command = next((a for a in argv if a in COMMANDS), None)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        as_json = getattr(args, "json", False) or getattr(args, "format", None) in ("json", "sarif")
        command = args.command
        if not getattr(args, "run", None):
            parser.print_help()
            return 2
        return int(args.run(args) or 0)
    except CertexplainError as e:
        report(e, command, as_json)
        return 2
    except MemoryError:
        pass                              # reported below, once its frames are freed
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0
    import gc
    gc.collect()
    from .budget import out_of_memory
    report(out_of_memory(command), command, as_json)
    return 2


def report(e: CertexplainError, command: str | None, as_json: bool) -> None:
    """An error users caused: `{"error": {kind, message, location}}` on stdout under --json,
    else one line on stderr (with the usage line for a command line that does not parse)."""
    from .commands.errors import error_object
    if as_json:
        print(json.dumps({"error": error_object(e)}, default=str))
        return
    if isinstance(e, UsageError):
        print(e.usage.rstrip(), file=sys.stderr)
    print(f"certexplain{' ' + command if command else ''}: {'error: ' if isinstance(e, UsageError) else ''}{e}",
          file=sys.stderr)


def entry() -> int:
    """The `certexplain` program: main() within the command line's memory budget (budget.py;
    main() itself, called from Python, leaves the caller's process as it is)."""
    from .budget import apply
    try:
        apply()
    except CertexplainError as e:
        report(e, None, "--json" in sys.argv[1:])
        return 2
    return main()


if __name__ == "__main__":
    sys.exit(entry())
