"""Columnar decision traces: the same records as the JSON Lines trace, in Parquet (pyarrow).

One column per state variable (`state/<var>`: float64 for real, int64 for int, bool, and
dictionary-encoded strings for enum; null when the reading is missing), `request`,
`candidate`, `behaviour`, `active` and `binding` (lists of constraint ids), one column per
margin (`margin/<id>`; +inf and -inf as themselves, null in traces of format 1, which
could not tell them apart), `members/<collection>` (each tick's member list, a list of
structs {id, fields...}; null when the state lists none), `state/t` (the state's own time,
read by a controller with memory) and `memory` (a struct of the controller's memory cells,
by their names, `clock.started`, `within1.last`, ...; null for an envelope without memory),
and `input_errors`
(JSON text, null when there are none). A reading the column's type cannot hold (a string
for a real variable, say) is kept exactly in `state_other` (JSON text). The header facts
(format, envelope id, version, digest) are the file's key-value metadata under
"certexplain", with the variable kinds and constraint ids.

Parquet is written whole: rows are buffered and written in row groups to a temporary file
that replaces the target when the writer closes, so a reader never sees half a file (a crash
loses the unwritten rows, and the target stays as it was). Live recording on a robot stays
JSON Lines, which loses at most one line; Parquet is for archives and fleets."""
from __future__ import annotations

import json
import math
from bisect import bisect_right
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..decision import Decision, margin_json
from ..errors import CertexplainError
from ..outfile import OutputError, Replacement, WriterLock, check_target
from ..state import jsonable
from ..trace import FORMAT, FORMATS, Trace, TraceError, header, record_problem

LAYOUT = "certexplain-parquet/2"
META = b"certexplain"
ROW_GROUP = 131_072
STATE, MARGIN, MEMBERS, MEMORY = "state/", "margin/", "members/", "memory"
TIME = STATE + "t"                       # the state's own `t` (a controller with memory reads it)


def _pa():
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise TraceError("Parquet traces need pyarrow: pip install 'certexplain[fleet]'") from None
    return pyarrow


def memory_cells(env) -> list[tuple[str, str]]:
    """(cell name, kind) of the controller's memory cells: bool, real or word."""
    names = getattr(env, "_cell_names", ()) or ()
    initial = getattr(env, "_initial", ()) or ()
    kinds = {bool: "bool", str: "enum"}
    return [(n, kinds.get(type(v), "real")) for n, v in zip(names, initial)]


def schema(env):
    """The Arrow schema of a trace recorded under `env` (header facts in its metadata)."""
    pa = _pa()
    word = pa.dictionary(pa.int32(), pa.string())
    types = {"real": pa.float64(), "int": pa.int64(), "bool": pa.bool_(), "enum": word}
    fields = [pa.field("t", pa.float64(), nullable=False)]
    fields += [pa.field(STATE + name, types[v.type.kind]) for name, v in env.spec.variables.items()]
    if "t" not in env.spec.variables:
        fields.append(pa.field(TIME, pa.float64()))
    colls = env.spec.collections if getattr(env.spec, "layout", None) is None else {}
    plain = {"real": pa.float64(), "int": pa.int64(), "bool": pa.bool_(), "enum": pa.string()}
    for cname, coll in colls.items():
        member = pa.struct([pa.field("id", pa.string())]
                           + [pa.field(f, plain[v.type.kind]) for f, v in coll.fields.items()])
        fields.append(pa.field(MEMBERS + cname, pa.list_(member)))
    cells = memory_cells(env)
    if cells:
        fields.append(pa.field(MEMORY, pa.struct([pa.field(n, plain[k]) for n, k in cells])))
    fields += [pa.field("state_other", pa.string()), pa.field("request", word),
               pa.field("candidate", word), pa.field("behaviour", word),
               pa.field("active", pa.list_(pa.string())), pa.field("binding", pa.list_(pa.string()))]
    fields += [pa.field(MARGIN + c, pa.float64()) for c in env.constraint_ids]
    fields.append(pa.field("input_errors", pa.string()))
    meta = dict(header(env), layout=LAYOUT,
                variables={n: v.type.kind for n, v in env.spec.variables.items()},
                constraints=list(env.constraint_ids),
                collections={c: {f: v.type.kind for f, v in k.fields.items()} for c, k in colls.items()},
                memory=[n for n, _ in cells])
    return pa.schema(fields, metadata={META: json.dumps(meta).encode()})


def _real(v):
    if type(v) is float:
        return v
    if isinstance(v, (int, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)):
        try:
            return float(v)
        except OverflowError:
            return _OTHER
    return _OTHER


def _int(v):
    if type(v) is int or isinstance(v, np.integer):
        return int(v) if -2**63 <= v < 2**63 else _OTHER
    if isinstance(v, (float, np.floating)) and math.isfinite(v) and float(v).is_integer() \
            and abs(v) < 2**63:
        return int(v)
    return _OTHER


def _bool(v):
    return bool(v) if isinstance(v, (bool, np.bool_)) else _OTHER


def _word(v):
    return v if isinstance(v, str) else _OTHER


_OTHER = object()
_CONVERT = {"real": _real, "int": _int, "bool": _bool, "enum": _word}


_KIND = {"double": "real", "int64": "int", "bool": "bool", "string": "enum"}   # Arrow type names


def _member_rows(ws, fields) -> list | object:
    """A member list as rows of the list<struct> column, or _OTHER when a column cannot
    hold it exactly (not a list of objects, an unknown key, a value of another type)."""
    if ws.__class__ is not list:
        return _OTHER
    known = {f for f, _ in fields}
    out = []
    for m in ws:
        if m.__class__ is not dict or not known.issuperset(k for k in m if k != "id"):
            return _OTHER
        i = m.get("id")
        if i is not None and i.__class__ is not str:
            return _OTHER
        row = {"id": i}
        for f, conv in fields:
            v = m.get(f)
            if v is not None:
                v = conv(v)
                if v is _OTHER:
                    return _OTHER
            row[f] = v
        out.append(row)
    return out


class ParquetTraceWriter:
    """Writes decisions to a Parquet trace; same use as trace.TraceWriter (append, close).

    It holds `<path>.lock` (one writer at a time, as for JSON Lines) and writes to a
    temporary file beside the target, renamed over it by `close`; an error, an exception
    or a signal in the `with` block discards it (the target stays as it was, or absent).
    An existing trace recorded under the same envelope is kept and appended to, unless
    `replace`."""

    def __init__(self, path: str | Path, envelope, row_group: int = ROW_GROUP, *, replace: bool = False):
        _pa()
        import pyarrow.parquet as pq
        self.path = Path(path)
        self.envelope = envelope
        self.schema = schema(envelope)
        self.row_group = row_group
        self._vars = [(n, _CONVERT[v.type.kind]) for n, v in envelope.spec.variables.items()]
        self._time = TIME in self.schema.names
        self._colls = [(f.name[len(MEMBERS):], [(g.name, _CONVERT[_KIND[str(g.type)]])
                                                for g in f.type.value_type if g.name != "id"])
                       for f in self.schema if f.name.startswith(MEMBERS)]
        self._cells = [(n, _CONVERT[k]) for n, k in memory_cells(envelope)]
        self._w = self._new = self._lock = None
        try:
            target = check_target(self.path, what="trace", force=True)
            self._lock = WriterLock(target, "trace")
            Replacement.sweep(target)
            existing = None
            if not replace and target.exists() and target.stat().st_size > 0:
                existing = open_parquet_trace(target)
                if existing.header.get("format") != FORMAT:
                    raise TraceError(f"{self.path}: a {existing.header.get('format')} trace; this writer "
                                     f"writes {FORMAT} records: write a new trace")
                if existing.header.get("digest") != envelope.digest:
                    raise TraceError(f"{self.path}: recorded under envelope digest "
                                     f"{str(existing.header.get('digest', '?'))[:12]}, not "
                                     f"{envelope.digest[:12]}; write a new trace")
            self._new = Replacement(target, what="trace", binary=True, suffix=".parquet")
            self._w = pq.ParquetWriter(str(self._new.tmp), self.schema, **write_options(self.schema))
            if existing is not None:
                f = existing.file()
                for i in range(f.num_row_groups):
                    self._w.write_table(f.read_row_group(i).cast(self.schema))
        except OutputError as e:
            self.discard()
            raise TraceError(str(e)) from None
        except OSError as e:
            self.discard()
            raise TraceError(f"{self.path}: cannot write the trace: {e.strerror or e}") from None
        except BaseException:
            self.discard()
            raise
        self._pa = _pa()
        self._reset()

    def _reset(self) -> None:
        self._cols: dict[str, list] = {f.name: [] for f in self.schema}

    def append(self, decision: Decision, t: float) -> None:
        """Buffer one tick (written at the next row group, and at close)."""
        c = self._cols
        c["t"].append(float(t))
        state, other = decision.state, None
        for name, conv in self._vars:
            v = state.get(name)
            if v is not None:
                x = conv(v)
                if x is _OTHER:
                    other = other or {}
                    other[name] = jsonable(v)
                    x = None
                v = x
            c[STATE + name].append(v)
        if self._time:
            v = state.get("t")
            if v is not None and _real(v) is _OTHER:
                other = other or {}
                other["t"] = jsonable(v)
                v = None
            c[TIME].append(None if v is None else _real(v))
        for cname, fields in self._colls:
            ws = state.get(cname)
            rows = None if ws is None else _member_rows(ws, fields)
            if rows is _OTHER:
                other = other or {}
                other[cname] = jsonable(ws)
                rows = None
            c[MEMBERS + cname].append(rows)
        if self._cells:
            mem = decision.memory_values
            c[MEMORY].append({n: (x if (x := conv(v)) is not _OTHER else None)
                              for (n, conv), v in zip(self._cells, mem)} if mem else None)
        c["state_other"].append(json.dumps(other, allow_nan=False) if other else None)
        c["request"].append(decision.request)
        c["candidate"].append(decision.candidate)
        c["behaviour"].append(decision.behaviour)
        c["active"].append(list(decision.active))
        c["binding"].append(list(decision.binding))
        for cid, m in zip(decision.ids, decision.values):
            c[MARGIN + cid].append(None if m != m else m)
        c["input_errors"].append(json.dumps(decision.input_errors, default=str)
                                 if decision.input_errors else None)
        if len(c["t"]) >= self.row_group:
            self.flush()

    def write_table(self, table) -> None:
        """Write rows already in this trace's schema (a converter's or a batch writer's)."""
        self.flush()
        self._w.write_table(table.select(self.schema.names).cast(self.schema))

    def flush(self) -> None:
        if not self._cols["t"]:
            return
        pa = self._pa
        arrays = []
        for f in self.schema:
            vals = self._cols[f.name]
            if pa.types.is_dictionary(f.type):
                arrays.append(pa.array(vals, type=pa.string()).dictionary_encode())
            else:
                arrays.append(pa.array(vals, type=f.type))
        try:
            self._w.write_table(pa.Table.from_arrays(arrays, schema=self.schema))
        except OSError as e:
            raise TraceError(f"{self.path}: cannot write the trace: {e.strerror or e}") from None
        self._reset()

    def fsync(self) -> None:
        """Parquet has no durable partial state; the file is complete once closed."""

    def close(self) -> None:
        """Finish the trace: the row groups' footer, then the rename over the target."""
        if self._w is None:
            return
        try:
            self.flush()
            self._w.close()
            self._w = None
            self._new.commit()
            self._new = None
        except OutputError as e:
            raise TraceError(str(e)) from None
        except OSError as e:
            raise TraceError(f"{self.path}: cannot write the trace: {e.strerror or e}") from None
        finally:
            self.discard()

    def discard(self) -> None:
        """Abandon the new trace (the target stays as it was)."""
        if self._w is not None:
            try:
                self._w.close()
            except Exception:
                pass
            self._w = None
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


def write_options(schema) -> dict:
    """zstd; dictionaries for words; byte-stream split for floats (their bytes compress apart)."""
    pa = _pa()
    floats = [f.name for f in schema if pa.types.is_floating(f.type)]
    words = [f.name for f in schema if not pa.types.is_floating(f.type)]
    return {"compression": "zstd", "use_dictionary": words, "use_byte_stream_split": floats,
            "write_statistics": ["t"]}


@contextmanager
def reading(path):
    """Turn pyarrow's errors on a damaged file (bit flips, truncation) into a TraceError
    naming the file."""
    try:
        yield
    except CertexplainError:
        raise
    except (OSError, ValueError, TypeError, KeyError, IndexError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise TraceError(f"{path}: a corrupt Parquet trace (cannot read it: {first[:200]})") from None


REQUIRED = ("t", "request", "candidate", "behaviour", "active", "binding")


def check_times(path, t) -> None:
    """The JSON Lines reader's rule for `t`: finite numbers, in time order (TraceError
    naming the file and the row)."""
    bad = ~np.isfinite(t)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise TraceError(f"{path}: row {i}: not a decision record: 't' must be a finite number "
                         f"of seconds, got {float(t[i])!r}")
    back = np.flatnonzero(t[1:] < t[:-1])
    if len(back):
        i = int(back[0]) + 1
        raise TraceError(f"{path}: row {i}: record at t = {t[i]:g} follows one at t = {t[i - 1]:g}: "
                         "records must be in time order")


class ParquetTrace:
    """A Parquet trace opened for reading: the interface of trace.Trace (iteration in time
    order, at(t), last()), records exactly as JSON Lines records, plus columnar access."""

    def __init__(self, path: Path, header_: dict, meta: dict, envelope=None):
        self.path = path
        self.header = header_
        self.meta = meta
        self.envelope = envelope                 # with one, served records are re-decided
        self.notes: list[str] = []
        self.torn = None
        self.warnings: list[str] = []
        self._t = None
        self._file = None

    def file(self):
        if self._file is None:
            import pyarrow.parquet as pq
            with reading(self.path):
                self._file = pq.ParquetFile(self.path)
        return self._file

    def validate(self) -> None:
        """The columns every record needs, and `t` as the JSON Lines reader checks it."""
        pa = _pa()
        f = self.file()
        names = f.schema_arrow.names
        missing = [c for c in REQUIRED if c not in names]
        if missing:
            raise TraceError(f"{self.path}: not a decision trace: no {missing[0]!r} column")
        typ = f.schema_arrow.field("t").type
        if not (pa.types.is_floating(typ) or pa.types.is_integer(typ)):
            raise TraceError(f"{self.path}: not a decision record: 't' must be a finite number of "
                             f"seconds, but the column holds {typ}")
        with reading(self.path):
            col = f.read(columns=["t"]).column("t")
        if col.null_count:
            i = int(np.flatnonzero(~col.is_valid().to_numpy(zero_copy_only=False))[0])
            raise TraceError(f"{self.path}: row {i}: not a decision record: 't' must be a finite "
                             "number of seconds, got null")
        t = col.to_numpy().astype(float)
        check_times(self.path, t)
        self._t = t

    def _records(self, table, first: int) -> list[dict]:
        """Rows as records, each shape-checked as the JSON Lines reader checks a line."""
        with reading(self.path):
            recs = records_of(table)
        for k, rec in enumerate(recs):
            problem = record_problem(rec)
            if problem:
                raise TraceError(f"{self.path}: row {first + k}: not a decision record: {problem}")
        return recs

    @property
    def variables(self) -> dict[str, str]:
        return dict(self.meta.get("variables", {}))

    def __len__(self) -> int:
        return self.file().metadata.num_rows

    def __iter__(self):
        f = self.file()
        first = 0
        for i in range(f.num_row_groups):
            with reading(self.path):
                table = f.read_row_group(i)
            yield from self._records(table, first)
            first += table.num_rows

    def records(self) -> list[dict]:
        return list(self)

    def times(self) -> np.ndarray:
        if self._t is None:
            self.validate()
        return self._t

    def _row(self, i: int) -> dict:
        f = self.file()
        start = 0
        for g in range(f.num_row_groups):
            n = f.metadata.row_group(g).num_rows
            if i < start + n:
                with reading(self.path):
                    table = f.read_row_group(g).slice(i - start, 1)
                rec = self._records(table, i)[0]
                if "memory" not in rec and self._memoryless_layout():
                    rec["memory"] = self._memories()[i]
                    rec["state"].setdefault("t", rec["t"])
                return rec
            start += n
        raise IndexError(i)

    def _memoryless_layout(self) -> bool:
        """A trace of the first Parquet layout (no memory column) served under an envelope
        with memory: the memory each tick read is recomputed from the ticks before it."""
        return (self.envelope is not None and self.meta.get("layout") == "certexplain-parquet/1"
                and bool(memory_cells(self.envelope)))

    def _memories(self) -> list[dict]:
        if getattr(self, "_mem", None) is None:
            ctl = self.envelope.controller()
            out = []
            for rec in self:
                state = dict(rec["state"])
                state.setdefault("t", rec["t"])
                out.append({k: jsonable(v) for k, v in ctl.memory.items()})
                try:
                    ctl.step(state, rec.get("request"))
                except Exception:          # an odd record: its own re-decision reports it
                    ctl.reset()
            self._mem = out
        return self._mem

    # records served for explanation are re-decided, as trace.Trace does
    redecide = Trace.redecide
    _decide = Trace._decide

    def first(self) -> dict | None:
        return self.redecide(self._row(0)) if len(self) else None

    def last(self) -> dict | None:
        n = len(self)
        return self.redecide(self._row(n - 1)) if n else None

    def at(self, t: float) -> dict | None:
        """The record in force at time t: the last with record.t <= t."""
        i = bisect_right(self.times(), t)
        return self.redecide(self._row(i - 1)) if i else None

    def latest_with(self, behaviour: str, t: float, limit: int | None = None) -> dict | None:
        """The latest record at or before t whose decision was `behaviour` (the whole
        column is searched at once, so `limit` needs no use here)."""
        with reading(self.path):
            table = self.file().read(columns=["t", "behaviour"])
        ts = table.column("t").to_numpy()
        b = table.column("behaviour").combine_chunks()
        words = b.dictionary.to_pylist() if hasattr(b, "dictionary") else None
        if words is None:
            hit = np.array([x == behaviour for x in b.to_pylist()], dtype=bool)
        elif behaviour not in words:
            return None
        else:
            hit = b.indices.to_numpy(zero_copy_only=False) == words.index(behaviour)
        rows = np.flatnonzero(hit & (ts <= t))
        return self.redecide(self._row(int(rows[-1]))) if len(rows) else None


def records_of(table) -> list[dict]:
    """Rows of a trace table as trace records ({t, state, request, ...})."""
    names = table.column_names
    cols = {n: table.column(n).to_pylist() for n in names}
    svars = [(n[len(STATE):], cols[n]) for n in names if n.startswith(STATE)]
    mids = [(n[len(MARGIN):], cols[n]) for n in names if n.startswith(MARGIN)]
    lists = [(n[len(MEMBERS):], cols[n]) for n in names if n.startswith(MEMBERS)]
    other, errs, mem = cols.get("state_other"), cols.get("input_errors"), cols.get(MEMORY)
    out = []
    for i, t in enumerate(cols["t"]):
        state = {v: c[i] for v, c in svars if c[i] is not None}
        for cname, c in lists:
            if c[i] is not None:
                state[cname] = [{k: x for k, x in m.items() if x is not None} for m in c[i]]
        if other is not None and other[i]:
            state.update(json.loads(other[i]))
        rec = {"t": t, "state": state, "request": cols["request"][i],
               "candidate": cols["candidate"][i], "behaviour": cols["behaviour"][i],
               "active": cols["active"][i] or [], "binding": cols["binding"][i] or [],
               "margins": {c: None if m[i] is None else margin_json(m[i]) for c, m in mids}}
        if errs is not None and errs[i]:
            rec["input_errors"] = json.loads(errs[i])
        if mem is not None and mem[i] is not None:
            rec["memory"] = {k: x if x.__class__ is not float or math.isfinite(x) else jsonable(x)
                             for k, x in mem[i].items()}
        out.append(rec)
    return out


def read_meta(path: Path) -> dict:
    _pa()
    import pyarrow.parquet as pq
    try:
        md = pq.read_schema(path).metadata or {}
    except Exception as e:                     # pyarrow raises ArrowInvalid/OSError variants
        raise TraceError(f"{path}: not a certexplain trace (not a readable Parquet file: "
                         f"{str(e).splitlines()[0] if str(e) else type(e).__name__})") from None
    raw = md.get(META)
    try:
        meta = json.loads(raw) if raw else None
    except (json.JSONDecodeError, UnicodeDecodeError):
        meta = None
    if not isinstance(meta, dict) or meta.get("format") not in FORMATS:
        raise TraceError(f"{path}: a Parquet file but not a certexplain trace "
                         "(no certexplain header in its metadata)")
    return meta


def open_parquet_trace(path: str | Path, envelope=None) -> ParquetTrace:
    """Open a Parquet trace; with an envelope, refuse one recorded under a different digest."""
    path = Path(path)
    if not path.exists():
        raise TraceError(f"{path}: no such trace file")
    meta = read_meta(path)
    h = {k: meta.get(k) for k in ("format", "envelope", "version", "digest")}
    if envelope is not None and h.get("digest") != envelope.digest:
        raise TraceError(f"{path}: recorded under envelope {h.get('envelope')!r} "
                         f"{h.get('version')} (digest {str(h.get('digest'))[:12]}), but the loaded "
                         f"envelope {envelope.id!r} {envelope.version} has digest "
                         f"{envelope.digest[:12]}: explanations would not be grounded in the P it ran under")
    tr = ParquetTrace(path, h, meta, envelope)
    tr.validate()
    return tr
