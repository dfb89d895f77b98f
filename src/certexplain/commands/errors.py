"""Errors as JSON: `{"kind", "message", "location"}` for an error users caused.

The location is the error's own when it knows it (a SpecError's file:line:col), else a
leading `FILE[:LINE[:COL]]: ` of its message that names an existing file or folder (or
standard input), which is then cut from the message."""
from __future__ import annotations

import re
from pathlib import Path

from ..errors import CertexplainError, SpecError

KINDS = {"SpecError": "spec", "StateError": "state", "QueryError": "query", "TraceError": "trace",
         "ScenarioError": "scenario", "CertificateError": "certificate", "UsageError": "usage"}
STDIN = ("-", "<stdin>")
_LINE_COL = re.compile(r":(\d+)(?::(\d+))?")


def kind_of(e: CertexplainError) -> str:
    """The nearest known class in the error's ancestry names its kind; `input` otherwise."""
    return next((KINDS[c.__name__] for c in type(e).__mro__ if c.__name__ in KINDS), "input")


def split_location(message: str) -> tuple[str | None, str]:
    """("FILE:LINE:COL", rest) when the message starts with a path that exists, followed by
    `:` (or ` [section]`), else (None, message)."""
    best = None
    for i, ch in enumerate(message[:1024]):
        if i == 0 or not (ch == ":" or message.startswith(" [", i)):
            continue
        head = message[:i]
        if head in STDIN or _exists(head):
            best = i
    if best is None:
        return None, message
    loc, rest = message[:best], message[best:]
    m = _LINE_COL.match(rest)
    if m:
        loc, rest = loc + m.group(0), rest[m.end():]
    return loc, rest[2:] if rest.startswith(": ") else rest.lstrip(": ")


def _exists(path: str) -> bool:
    try:
        return Path(path).exists()
    except (OSError, ValueError):
        return False


def error_object(e: CertexplainError) -> dict:
    if isinstance(e, SpecError):
        message = f"{e.where}: {e.message}" if e.where else e.message
        out = {"kind": "spec", "message": message, "location": e.location}
        if e.expr:
            out["expr"] = e.expr
        return out
    if e.location is not None:
        return {"kind": kind_of(e), "message": str(e), "location": e.location}
    loc, message = split_location(str(e))
    return {"kind": kind_of(e), "message": message, "location": loc}
