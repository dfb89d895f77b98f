"""Where a dialogue reads decisions from: a recorded trace, a live simulation, one state.

Each gives records in the trace's format (`trace.record`): {t, state, request, candidate,
behaviour, active, binding, margins}."""
from __future__ import annotations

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
    """A recorded trace, read by bisection; never loaded whole. Every record served is
    re-decided from its state (`Trace.redecide`): a forged decision is never explained."""

    SCAN_LIMIT = 200_000          # records looked back through for `latest_with`

    def __init__(self, path: str | Path, env):
        self.trace: Trace = open_trace(path, env)
        self._first = None
        self._recent: dict[float, dict | None] = {}    # the few times under discussion

    def at(self, t):
        if t not in self._recent:
            if len(self._recent) >= 8:
                self._recent.pop(next(iter(self._recent)))
            self._recent[t] = self.trace.at(t)
        return self._recent[t]

    def first(self):
        if self._first is None:
            self._first = self.trace.first()
        return self._first

    def last(self):
        return self.trace.last()

    def latest_with(self, behaviour, t):
        return self.trace.latest_with(behaviour, t, self.SCAN_LIMIT)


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
