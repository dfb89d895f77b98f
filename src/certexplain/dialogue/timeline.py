"""Where a dialogue reads decisions from: a recorded trace, a live simulation, one state.

Each gives records in the trace's format (`trace.record`): {t, state, request, candidate,
behaviour, active, binding, margins}."""
from __future__ import annotations

import json
from pathlib import Path

from ..errors import QueryError
from ..trace import Trace, open_trace, record


class Timeline:
    """Records by time. `at(t)` is the record in force at t (the last with record.t <= t)."""

    def at(self, t: float) -> dict | None:
        raise NotImplementedError

    def first(self) -> dict | None:
        raise NotImplementedError

    def last(self) -> dict | None:
        raise NotImplementedError

    def latest_with(self, behaviour: str, t: float) -> dict | None:
        """The latest record at or before t whose decision was `behaviour`."""
        raise NotImplementedError

    def span(self) -> tuple[float, float] | None:
        a, b = self.first(), self.last()
        return None if a is None or b is None else (a["t"], b["t"])

    def check_time(self, t: float) -> float:
        """t itself when it lies within the recording, else a QueryError naming the span."""
        span = self.span()
        if span is None:
            raise QueryError("the trace has no decisions recorded")
        if not span[0] <= t <= span[1]:
            raise QueryError(f"time {t:g} is outside the trace (it runs from t = {span[0]:g} to {span[1]:g})")
        return t


class StateTimeline(Timeline):
    """A single state, decided once (t = 0)."""

    def __init__(self, env, state: dict, request: str | None = None):
        self.rec = record(env.decide(state, request=request), 0.0)

    def at(self, t):
        return self.rec

    def first(self):
        return self.rec

    def last(self):
        return self.rec

    def latest_with(self, behaviour, t):
        return self.rec if self.rec["behaviour"] == behaviour else None

    def check_time(self, t):
        if t != 0:
            raise QueryError("a single state has no timeline: --at applies to --trace only")
        return t


class TraceTimeline(Timeline):
    """A recorded trace, read by bisection; never loaded whole."""

    SCAN_LIMIT = 200_000          # records looked back through for `latest_with`

    def __init__(self, path: str | Path, env):
        self.trace: Trace = open_trace(path, env)
        self._first = None

    def at(self, t):
        return self.trace.at(t)

    def first(self):
        if self._first is None:
            for rec in self.trace:
                self._first = rec
                break
        return self._first

    def last(self):
        return self.trace.last()

    def latest_with(self, behaviour, t):
        if hasattr(self.trace, "latest_with"):          # a columnar trace answers by itself
            return self.trace.latest_with(behaviour, t)
        n = 0
        for raw in _reverse_lines(self.trace.path):
            try:
                rec = json.loads(raw)
            except (json.JSONDecodeError, UnicodeDecodeError):
                continue
            if not isinstance(rec, dict) or "t" not in rec:
                return None                       # reached the header
            if rec["t"] <= t and rec.get("behaviour") == behaviour:
                return rec
            n += 1
            if n > self.SCAN_LIMIT:
                return None
        return None


class LiveTimeline(Timeline):
    """A simulation in progress: the records so far, kept in memory."""

    def __init__(self):
        self.records: list[dict] = []

    def append(self, rec: dict) -> None:
        self.records.append(rec)

    def at(self, t):
        from bisect import bisect_right
        i = bisect_right([r["t"] for r in self.records], t)
        return self.records[i - 1] if i else None

    def first(self):
        return self.records[0] if self.records else None

    def last(self):
        return self.records[-1] if self.records else None

    def latest_with(self, behaviour, t):
        for r in reversed(self.records):
            if r["t"] <= t and r["behaviour"] == behaviour:
                return r
        return None


def _reverse_lines(path: Path, block: int = 1 << 16):
    """The file's lines, last first, read in blocks from the end."""
    with open(path, "rb") as f:
        f.seek(0, 2)
        pos, rest = f.tell(), b""
        while pos > 0:
            step = min(block, pos)
            pos -= step
            f.seek(pos)
            chunk = f.read(step) + rest
            lines = chunk.split(b"\n")
            rest = lines[0]
            for line in reversed(lines[1:]):
                if line.strip():
                    yield line
        if rest.strip():
            yield rest
