"""The decision trace D_t = {S_t, u_t, C_t}: append-only JSON Lines.

Line 1 is a header naming the envelope (id, version, sha256 digest of its canonical
content); every further line is one tick. The writer flushes each record, so a crash
loses at most the line being written; the reader reports such a torn last line instead
of failing. Records are in time order, so a time is found by bisection over byte offsets
without reading the whole file.

Writing never destroys what is not a trace: a new trace is written beside its path and
renamed over it when complete, an existing file that is not a trace is kept unless
forced, and one writer at a time holds `<trace>.lock`. Reading checks every record's
shape, and with an envelope the records served for explanation (`at`, `first`, `last`,
`latest_with`) are re-decided from their state: the recorded decision is never taken on
trust (a mismatch is noted in `Trace.notes` and the record's `mismatch`)."""
from __future__ import annotations

import json
import math
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

from .decision import Decision, is_margin_json, margin_json, margin_value
from .errors import CertexplainError, StateError
from .outfile import OutputError, Replacement, WriterLock, check_target
from .state import is_number, json_value, jsonable

FORMAT = "certexplain-trace/2"      # non-finite margins as "Infinity" / "-Infinity"
FORMATS = ("certexplain-trace/1", FORMAT)   # format 1 wrote them as null; still read
MAX_LINE_BYTES = 16 * 2**20         # a longer line is not a record
_BAD = object()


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
    if decision.memory_names:                # a controller with memory: what this tick read
        rec["memory"] = {k: jsonable(v) for k, v in zip(decision.memory_names, decision.memory_values)}
    return rec


def served(rec: dict | None) -> dict | None:
    """A record as explanations read it: a tick of a controller with memory carries that
    memory in its state (certexplain.temporal judges the state as that tick)."""
    if rec is None or "memory" not in rec:
        return rec
    return {**rec, "state": {**rec["state"], "memory": rec["memory"]}}


def is_trace(path: Path) -> bool:
    """Whether `path` starts with a certexplain trace header."""
    try:
        read_header(path)
    except TraceError:
        return False
    return True


class TraceWriter:
    """Writes decisions to a trace file, one flushed line per tick, holding `<path>.lock`.

    By default it appends to the trace at `path` (which must be a trace of this envelope)
    or starts one there. With `replace=True` it writes a new trace beside `path` that
    replaces it on a clean `close` (an error or exception leaves the old file untouched).
    A file at `path` that is not a trace (nor empty) is refused unless `force`; a
    directory, device, FIFO or socket is always refused."""

    def __new__(cls, path, envelope, *args, force: bool = False, **kwargs):
        """A path ending in .parquet gets the columnar writer (certexplain.fleet.columnar),
        under the same rule: a file that is not a trace is never overwritten unless force."""
        if cls is TraceWriter and str(path).lower().endswith(".mcap"):
            from .fleet.mcap_trace import MCAPTraceWriter, is_mcap_trace
            try:
                check_target(Path(path), what="trace", force=force, ours=is_mcap_trace)
            except OutputError as e:
                raise TraceError(str(e)) from None
            return MCAPTraceWriter(path, envelope, replace=bool(kwargs.get("replace")))
        if cls is TraceWriter and str(path).lower().endswith(".parquet"):
            from .fleet.columnar import ParquetTraceWriter, open_parquet_trace

            def ours(p: Path) -> bool:
                try:
                    open_parquet_trace(p)
                except (TraceError, OSError, ValueError):
                    return False
                return True
            try:
                check_target(Path(path), what="trace", force=force, ours=ours)
            except OutputError as e:
                raise TraceError(str(e)) from None
            return ParquetTraceWriter(path, envelope, replace=bool(kwargs.get("replace")))
        return super().__new__(cls)

    def __init__(self, path: str | Path, envelope, *, replace: bool = False, force: bool = False):
        self.path = Path(path)
        self.envelope = envelope
        self._lock = self._new = None
        self._last_t = -math.inf
        try:
            target = check_target(self.path, what="trace", force=force, ours=is_trace)
            self._lock = WriterLock(target, "trace")
            Replacement.sweep(target)            # left by a writer killed mid-run
            target = check_target(self.path, what="trace", force=force, ours=is_trace)
            appending = (not replace and target.exists() and target.stat().st_size > 0
                         and (not force or is_trace(target)))
            if appending:
                self._check_envelope(target)
                self._last_t = self._resume(target)
                self._f = open(target, "a", encoding="utf-8")
            else:
                self._new = Replacement(target, what="trace")
                self._f = self._new.file
                self._write(header(envelope))
                if not replace:                   # a new trace to append to: visible now
                    self._new.commit()
                    self._new = None
                    self._f = open(target, "a", encoding="utf-8")
        except OutputError as e:
            self._release()
            raise TraceError(str(e)) from None
        except OSError as e:
            self._release()
            raise TraceError(f"{self.path}: cannot write the trace: {e.strerror or e}") from None
        except BaseException:
            self._release()
            raise
        self._encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode

    def _check_envelope(self, target: Path) -> None:
        existing = read_header(target)
        if existing.get("format") != FORMAT:
            raise TraceError(f"{self.path}: a {existing.get('format')} trace; this writer writes "
                             f"{FORMAT} records: write a new trace")
        if existing.get("digest") != self.envelope.digest:
            raise TraceError(f"{self.path}: recorded under envelope digest "
                             f"{existing['digest'][:12]}, not {self.envelope.digest[:12]}; "
                             "write a new trace")

    def _resume(self, target: Path) -> float:
        """Before appending: drop a torn last line (a crashed writer's fragment, which
        readers ignore; appended to, it would corrupt the next record) and return the last
        record's time (records stay in time order)."""
        with open(target, "rb+") as f:
            f.seek(0, 2)
            size = f.tell()
            f.seek(max(0, size - 1))
            if size and f.read(1) != b"\n":
                tail = _last_newline(f, size)
                f.truncate(tail)
        last = Trace(target, read_header(target))._last()
        return last["t"] if last is not None else -math.inf

    def _write(self, obj: dict) -> None:
        self._f.write(json.dumps(obj, separators=(",", ":")) + "\n")
        self._f.flush()

    def append(self, decision: Decision, t: float) -> None:
        """Write one tick and flush it (a crash loses at most the line being written).
        Times must not go backwards (readers find a time by bisection)."""
        if t.__class__ is not float and t.__class__ is not int:
            if not is_number(t):
                raise TraceError(f"{self.path}: record time t = {t!r} is not a number")
            t = float(t)
        if not (t >= self._last_t and math.isfinite(t)):
            raise TraceError(f"{self.path}: record time t = {t!r} is not a finite number at or "
                             f"after the last record's t = {self._last_t:g}: records are in time order")
        self._last_t = t
        try:                                   # fast path: every number finite
            line = self._encode(record(decision, t, sanitize=False))
        except (ValueError, TypeError):        # -inf margins (fail-safe), NaN, unusable readings
            line = self._encode(record(decision, t))
        try:
            self._f.write(line + "\n")
            self._f.flush()
        except OSError as e:
            raise TraceError(f"{self.path}: cannot write the trace: {e.strerror or e}") from None

    def fsync(self) -> None:
        os.fsync(self._f.fileno())

    def close(self) -> None:
        """Finish the trace (a replacing writer renames it into place now)."""
        try:
            if self._new is not None:
                self._new.commit()
            else:
                self._f.close()
        except OutputError as e:
            raise TraceError(str(e)) from None
        finally:
            self._new = None
            self._release()

    def discard(self) -> None:
        """Abandon a replacing writer's new trace (the old file stays as it was)."""
        if self._new is not None:
            self._new.discard()
            self._new = None
        else:
            self._f.close()
        self._release()

    def _release(self) -> None:
        if self._new is not None:
            self._new.discard()
            self._new = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, kind, *exc):
        if kind is None:
            self.close()
        else:
            self.discard()


def _last_newline(f, size: int) -> int:
    """The offset just after the last newline of an open file (0 if it has none)."""
    pos = size
    while pos > 0:
        step = min(1 << 16, pos)
        pos -= step
        f.seek(pos)
        i = f.read(step).rfind(b"\n")
        if i >= 0:
            return pos + i + 1
    return 0


def read_header(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            first = f.readline(MAX_LINE_BYTES)
    except OSError as e:
        raise TraceError(f"{path}: cannot read the trace: {e.strerror or e}") from None
    h = _loads(first)
    if not isinstance(h, dict) or h.get("format") not in FORMATS:
        got = h.get("format") if isinstance(h, dict) else None
        raise TraceError(f"{path}:1: not a certexplain trace "
                         + (f"(format {got!r})" if got is not None else "(no header line)"))
    bad = [k for k in ("envelope", "version", "digest") if not isinstance(h.get(k), str)]
    if bad:
        raise TraceError(f"{path}:1: not a certexplain trace (its header has no {bad[0]} string)")
    return h


def _loads(line: bytes):
    """A line's JSON value, or _BAD (never an exception: nesting bombs, huge literals,
    duplicate keys and bad UTF-8 are all just 'not JSON')."""
    try:
        return json_value(line)
    except (ValueError, RecursionError, StateError):
        return _BAD


def _is_number(v) -> bool:
    return v.__class__ is float or v.__class__ is int


def record_problem(rec) -> str | None:
    """Why a JSON value is not a decision record, or None when it is one."""
    if rec.__class__ is not dict:
        return f"a record is a JSON object, got {type(rec).__name__}"
    if "format" in rec:
        return "a second header (a trace has one; traces are not concatenated)"
    t = rec.get("t")
    if not _is_number(t) or not math.isfinite(t):
        return f"'t' must be a finite number of seconds, got {_brief(t)}"
    if rec.get("state").__class__ is not dict:
        return "'state' must be an object"
    for k in ("behaviour", "candidate"):
        if rec.get(k).__class__ is not str:
            return f"{k!r} must be a behaviour name, got {_brief(rec.get(k))}"
    r = rec.get("request")
    if r is not None and r.__class__ is not str:
        return f"'request' must be a behaviour name or null, got {_brief(r)}"
    for k in ("active", "binding"):
        v = rec.get(k)
        if v.__class__ is not list or not all(x.__class__ is str for x in v):
            return f"{k!r} must be a list of constraint ids"
    m = rec.get("margins")
    if m.__class__ is not dict or not all(map(is_margin_json, m.values())):
        return "'margins' must map constraint ids to numbers, \"Infinity\" or \"-Infinity\" (or null)"
    e = rec.get("input_errors")
    if e is not None and (e.__class__ is not list or not all(x.__class__ is dict for x in e)):
        return "'input_errors' must be a list of objects"
    if "memory" in rec and rec["memory"].__class__ is not dict:
        return "'memory' must be an object (the controller's memory cells)"
    return None


def _brief(v) -> str:
    text = json.dumps(v, default=repr) if not isinstance(v, float) else repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _close(recorded, now) -> bool:
    """Whether a recorded margin is the one re-decided (JSON values; a format-1 null stands
    for either infinity)."""
    a, b = margin_value(recorded), margin_value(now)
    if a is None or b is None:
        return (a is None and (b is None or not math.isfinite(b))) or (b is None and a is None)
    if not (math.isfinite(a) and math.isfinite(b)):
        return a == b
    return (a >= 0) == (b >= 0) and abs(a - b) <= 1e-9 * (1 + abs(a))


@dataclass
class Trace:
    """A trace opened for reading: header, and records found by time or by index."""
    path: Path
    header: dict
    offsets: list[int] | None = None
    torn: str | None = None               # the torn last line's fragment, if any
    warnings: list[str] = field(default_factory=list)
    envelope: object = None               # with one, served records are re-decided
    notes: list[str] = field(default_factory=list)   # records whose decision differs

    def __iter__(self):
        """Every record, shape-checked (not re-decided: what the trace records)."""
        with open(self.path, "rb") as f:
            f.readline(MAX_LINE_BYTES)
            lineno, prev = 1, None
            while True:
                line = f.readline(MAX_LINE_BYTES + 1)
                if not line:
                    break
                lineno += 1
                rec = self._parse(line, lineno)
                if rec is None:
                    continue
                if prev is not None and rec["t"] < prev:
                    raise TraceError(f"{self.path}:{lineno}: record at t = {rec['t']:g} follows one at "
                                     f"t = {prev:g}: records must be in time order")
                prev = rec["t"]
                yield rec

    def _parse(self, line: bytes, where, last: bool | None = None):
        """One line's record (shape-checked); None for a torn last line (reported once).
        `where` is a line number, or a byte offset (negative) turned into one on error."""
        if len(line) > MAX_LINE_BYTES:
            raise TraceError(f"{self.path}:{self._line(where)}: a line longer than "
                             f"{MAX_LINE_BYTES // 2**20} MiB is not a record")
        rec = _loads(line)
        if rec is _BAD:
            if (last if last is not None else not line.endswith(b"\n")):
                self.torn = line.decode("utf-8", "replace")
                msg = f"{self.path}:{self._line(where)}: torn last record ignored (the writer stopped mid-line)"
                if msg not in self.warnings:
                    self.warnings.append(msg)
                return None
            raise TraceError(f"{self.path}:{self._line(where)}: corrupt record (not JSON)")
        problem = record_problem(rec)
        if problem:
            raise TraceError(f"{self.path}:{self._line(where)}: not a decision record: {problem}")
        return rec

    def _line(self, where) -> int:
        if where >= 1:
            return where
        offset, n = -where, 1
        with open(self.path, "rb") as f:
            while offset > 0:
                chunk = f.read(min(offset, 1 << 20))
                if not chunk:
                    break
                n += chunk.count(b"\n")
                offset -= len(chunk)
        return n

    def records(self) -> list[dict]:
        return list(self)

    # records served for explanation ---------------------------------------------
    def redecide(self, rec: dict | None) -> dict | None:
        """The record as the envelope decides its state and request (without an envelope,
        the record as recorded). Where the recorded decision differs, the result carries
        `mismatch` {field: recorded value} and a note is added to `notes`: what is
        explained is the decision the state gives, never a recorded claim."""
        if rec is None or self.envelope is None:
            return served(rec)
        where = f"{self.path}: record at t = {rec['t']:g}"
        d = self._decide(rec)
        new = record(d, rec["t"])
        new["active"], new["binding"] = list(d.active), list(d.binding)
        differs = {k: rec[k] for k in ("behaviour", "candidate", "active", "binding")
                   if rec[k] != new[k]}
        old_m = rec["margins"]
        if set(old_m) != set(new["margins"]) or not all(_close(old_m[c], new["margins"][c]) for c in old_m):
            differs["margins"] = old_m
        if differs:
            new["mismatch"] = differs
            b = new["behaviour"]
            if "behaviour" in differs:
                others = sorted(set(differs) - {"behaviour"})
                note = (f"{where} says decision {rec['behaviour']!r}, but its state gives {b!r}"
                        + (f" ({', '.join(others)} differ too)" if others else "") + f": explaining {b!r}")
            else:
                note = (f"{where} records {', '.join(sorted(differs))} that its state does not give "
                        f"(the decision, {b!r}, is the same): explaining what the state gives")
            note += " (the trace may be forged or corrupt)"
            if note not in self.notes:
                self.notes.append(note)
        return served(new)

    def _decide(self, rec: dict):
        """The envelope's decision for a record's state and request (TraceError if the
        envelope cannot decide it: a request naming no behaviour, a key naming no variable)."""
        env = self.envelope
        request = rec.get("request")
        if request is not None and request not in env.spec.behaviours:
            raise TraceError(f"{self.path}: record at t = {rec['t']:g}: request {_brief(request)} "
                             f"is not a behaviour of {env.id}")
        try:
            if "memory" in rec:                  # a tick of a controller with memory
                return env.decide({**rec["state"], "memory": rec["memory"]}, request=request)
            return env.decide(rec["state"], request=request)
        except StateError as e:
            raise TraceError(f"{self.path}: record at t = {rec['t']:g}: {e}") from None

    def first(self) -> dict | None:
        for rec in self:
            return self.redecide(rec)
        return None

    def last(self) -> dict | None:
        """The last complete record (reads only the file's tail)."""
        return self.redecide(self._last())

    def _last(self) -> dict | None:
        size = self.path.stat().st_size
        with open(self.path, "rb") as f:
            f.readline(MAX_LINE_BYTES)
            start, back = f.tell(), 4096
            while True:
                pos = max(start, size - back)
                f.seek(pos)
                *complete, tail = f.read(size - pos).split(b"\n")
                if tail.strip():
                    rec = self._parse(tail, -(size - len(tail)))
                    if rec is not None:
                        return rec
                if pos > start:
                    complete = complete[1:]          # the first piece may be cut
                end = size - len(tail)
                for raw in reversed(complete):
                    end -= len(raw) + 1
                    if raw.strip():
                        return self._parse(raw + b"\n", -end)
                if pos == start:
                    return None
                if back > MAX_LINE_BYTES * 2:
                    raise TraceError(f"{self.path}: the last line is longer than "
                                     f"{MAX_LINE_BYTES // 2**20} MiB: not a record")
                back *= 4

    def at(self, t: float) -> dict | None:
        """The record in force at time t: the last with record.t <= t (bisection on bytes)."""
        return self.redecide(self._at(t))

    def _at(self, t: float) -> dict | None:
        with open(self.path, "rb") as f:
            f.readline(MAX_LINE_BYTES)
            lo = f.tell()
            hi = self.path.stat().st_size
            best = None

            def record_from(pos: int):
                """First complete record starting at or after byte pos, with its end offset."""
                f.seek(pos)
                if pos > lo:
                    f.seek(pos - 1)
                    if f.read(1) != b"\n":
                        f.readline(MAX_LINE_BYTES + 1)
                start = f.tell()
                line = f.readline(MAX_LINE_BYTES + 1)
                if not line:
                    return None, start, start
                rec = self._parse(line, -start, last=not line.endswith(b"\n") and f.tell() >= hi)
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

    def latest_with(self, behaviour: str, t: float, limit: int = 200_000) -> dict | None:
        """The latest record at or before t whose decision (re-decided with an envelope) is
        `behaviour`, looking back through at most `limit` records."""
        for n, (offset, raw) in enumerate(_reverse_lines(self.path)):
            if offset == 0 or n > limit:
                return None                          # reached the header, or looked far enough
            if not raw.strip():
                continue
            rec = self._parse(raw, -offset, last=n == 0 and not raw.endswith(b"\n"))
            if rec is not None and rec["t"] <= t:
                decided = rec["behaviour"] if self.envelope is None else self._decide(rec).behaviour
                if decided == behaviour:
                    return self.redecide(rec)
        return None


def _reverse_lines(path: Path, block: int = 1 << 16):
    """(offset, line) for the file's lines, last first, read in blocks from the end; each
    line keeps its newline (the last may have none: a torn tail)."""
    with open(path, "rb") as f:
        f.seek(0, 2)
        end = pos = f.tell()                 # [end, ...) is yielded; lines start at end
        while pos > 0:
            pos = max(0, pos - block)
            if end - pos > MAX_LINE_BYTES + block:
                raise TraceError(f"{path}: a line longer than {MAX_LINE_BYTES // 2**20} MiB is not a record")
            f.seek(pos)
            buf = f.read(end - pos)
            cut = len(buf)
            while cut > 0:
                j = buf.rfind(b"\n", 0, cut - 1)
                if j < 0:
                    break
                yield pos + j + 1, buf[j + 1:cut]
                cut = j + 1
            end = pos + cut
            if pos == 0 and cut > 0:
                yield 0, buf[:cut]


def open_trace(path: str | Path, envelope=None) -> Trace:
    """Open a trace; with an envelope, refuse a trace recorded under a different digest and
    re-decide the records served for explanation."""
    path = Path(path)
    if path.suffix.lower() == ".mcap":                # an MCAP trace (certexplain.fleet)
        from .fleet.mcap_trace import open_mcap_trace
        return open_mcap_trace(path, envelope)
    if path.suffix.lower() == ".parquet":             # a columnar trace (certexplain.fleet)
        from .fleet.columnar import open_parquet_trace
        return open_parquet_trace(path, envelope)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise TraceError(f"{path}: no such trace file") from None
    except OSError as e:
        raise TraceError(f"{path}: cannot read the trace: {e.strerror or e}") from None
    if stat.S_ISDIR(st.st_mode):
        raise TraceError(f"{path}: is a directory, not a trace file")
    if not stat.S_ISREG(st.st_mode):
        raise TraceError(f"{path}: is not a regular file (a trace is read by seeking)")
    h = read_header(path)
    if envelope is not None and h.get("digest") != envelope.digest:
        raise TraceError(f"{path}: recorded under envelope {h.get('envelope')!r} "
                         f"{h.get('version')} (digest {str(h.get('digest'))[:12]}), but the loaded "
                         f"envelope {envelope.id!r} {envelope.version} has digest "
                         f"{envelope.digest[:12]}: explanations would not be grounded in the P it ran under")
    return Trace(path, h, envelope=envelope)
