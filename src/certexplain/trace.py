"""The decision trace D_t = {S_t, u_t, C_t}: append-only JSON Lines.

Line 1 is a header naming the envelope (id, version, sha256 digest of its canonical
content); every further line is one tick. The writer flushes each record, so a crash
loses at most the line being written; the reader reports such a torn last line instead
of failing. Records are in time order, so a time is found by bisection over byte offsets
without reading the whole file."""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from .decision import Decision, margin_json
from .errors import CertexplainError
from .state import jsonable

FORMAT = "certexplain-trace/1"


class TraceError(CertexplainError):
    """A trace that cannot be used (not a trace, or recorded under a different envelope)."""


def header(envelope) -> dict:
    return {"format": FORMAT, "envelope": envelope.id, "version": envelope.version,
            "digest": envelope.digest}


def record(decision: Decision, t: float, *, sanitize: bool = True) -> dict:
    """The JSON record of one tick (non-finite numbers become strings/null when sanitize)."""
    state, margins = decision.state, dict(zip(decision.ids, decision.values))
    if sanitize:
        state = {k: jsonable(v) for k, v in state.items()}
        margins = {c: margin_json(m) for c, m in margins.items()}
    rec = {"t": t, "state": state, "request": decision.request, "candidate": decision.candidate,
           "behaviour": decision.behaviour, "active": decision.active,
           "binding": decision.binding, "margins": margins}
    if decision.input_errors:
        rec["input_errors"] = decision.input_errors
    return rec


class TraceWriter:
    """Appends decisions to a trace file; the header is written when the file is new/empty.
    A path ending in .parquet gets the columnar writer (certexplain.fleet.columnar)."""

    def __new__(cls, path, envelope, *args, **kwargs):
        if cls is TraceWriter and str(path).lower().endswith(".parquet"):
            from .fleet.columnar import ParquetTraceWriter
            return ParquetTraceWriter(path, envelope)
        return super().__new__(cls)

    def __init__(self, path: str | Path, envelope):
        self.path = Path(path)
        self.envelope = envelope
        fresh = not self.path.exists() or self.path.stat().st_size == 0
        if not fresh:
            existing = read_header(self.path)
            if existing.get("digest") != envelope.digest:
                raise TraceError(f"{self.path}: recorded under envelope digest "
                                 f"{existing.get('digest', '?')[:12]}, not {envelope.digest[:12]}; "
                                 "write a new trace")
        try:
            self._f = open(self.path, "a", encoding="utf-8")
        except OSError as e:
            raise TraceError(f"{self.path}: cannot write the trace: {e.strerror}") from None
        if fresh:
            self._write(header(envelope))
        self._encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode

    def _write(self, obj: dict) -> None:
        self._f.write(json.dumps(obj, separators=(",", ":")) + "\n")
        self._f.flush()

    def append(self, decision: Decision, t: float) -> None:
        """Write one tick and flush it (a crash loses at most the line being written)."""
        try:                                   # fast path: every number finite
            line = self._encode(record(decision, t, sanitize=False))
        except (ValueError, TypeError):        # -inf margins (fail-safe), NaN, numpy scalars
            line = self._encode(record(decision, t))
        self._f.write(line + "\n")
        self._f.flush()

    def fsync(self) -> None:
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_header(path: Path) -> dict:
    with open(path, "rb") as f:
        first = f.readline()
    try:
        h = json.loads(first)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise TraceError(f"{path}:1: not a certexplain trace (no header line)") from None
    if not isinstance(h, dict) or h.get("format") != FORMAT:
        raise TraceError(f"{path}:1: not a certexplain trace (format {h.get('format') if isinstance(h, dict) else None!r})")
    return h


@dataclass
class Trace:
    """A trace opened for reading: header, and records found by time or by index."""
    path: Path
    header: dict
    offsets: list[int] | None = None
    torn: str | None = None               # the torn last line's fragment, if any
    warnings: list[str] = field(default_factory=list)

    def __iter__(self):
        with open(self.path, "rb") as f:
            f.readline()
            for lineno, line in enumerate(f, start=2):
                rec = self._parse(line, lineno)
                if rec is not None:
                    yield rec

    def _parse(self, line: bytes, lineno: int):
        if not line.endswith(b"\n"):
            try:
                return json.loads(line)         # a complete last line without its newline
            except (json.JSONDecodeError, UnicodeDecodeError):
                self.torn = line.decode("utf-8", "replace")
                msg = f"{self.path}:{lineno}: torn last record ignored (the writer stopped mid-line)"
                if msg not in self.warnings:
                    self.warnings.append(msg)
                return None
        try:
            return json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise TraceError(f"{self.path}:{lineno}: corrupt record (not JSON)") from None

    def records(self) -> list[dict]:
        return list(self)

    def last(self) -> dict | None:
        """The last complete record (reads only the file's tail)."""
        size = self.path.stat().st_size
        with open(self.path, "rb") as f:
            f.readline()
            start, back = f.tell(), 4096
            while True:
                pos = max(start, size - back)
                f.seek(pos)
                *complete, tail = f.read().split(b"\n")
                if tail.strip():
                    rec = self._parse(tail, 0)
                    if rec is not None:
                        return rec
                if pos > start:
                    complete = complete[1:]          # the first piece may be cut
                for raw in reversed(complete):
                    if raw.strip():
                        return self._parse(raw + b"\n", 0)
                if pos == start:
                    return None
                back *= 4

    def at(self, t: float) -> dict | None:
        """The record in force at time t: the last with record.t <= t (bisection on bytes)."""
        with open(self.path, "rb") as f:
            f.readline()
            lo = f.tell()
            hi = self.path.stat().st_size
            best = None

            def record_from(pos: int):
                """First complete record starting at or after byte pos, with its end offset."""
                f.seek(pos)
                if pos > lo:
                    f.seek(pos - 1)
                    if f.read(1) != b"\n":
                        f.readline()
                start = f.tell()
                line = f.readline()
                if not line:
                    return None, start, start
                rec = self._parse(line, 0)
                return rec, start, f.tell()

            a, b = lo, hi
            while a < b:
                mid = (a + b) // 2
                rec, start, end = record_from(mid)
                if rec is None or start >= b:
                    b = mid
                    continue
                if rec["t"] <= t:
                    best = rec
                    a = end
                else:
                    b = mid
            return best


def open_trace(path: str | Path, envelope=None) -> Trace:
    """Open a trace; with an envelope, refuse a trace recorded under a different digest.
    A path ending in .parquet opens a columnar trace (certexplain.fleet.columnar)."""
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        from .fleet.columnar import open_parquet_trace
        return open_parquet_trace(path, envelope)
    if not path.exists():
        raise TraceError(f"{path}: no such trace file")
    h = read_header(path)
    if envelope is not None and h.get("digest") != envelope.digest:
        raise TraceError(f"{path}: recorded under envelope {h.get('envelope')!r} "
                         f"{h.get('version')} (digest {str(h.get('digest'))[:12]}), but the loaded "
                         f"envelope {envelope.id!r} {envelope.version} has digest "
                         f"{envelope.digest[:12]}: explanations would not be grounded in the P it ran under")
    return Trace(path, h)
