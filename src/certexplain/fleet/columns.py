"""Recorded ticks as columns for `Envelope.decide_batch`: a slice of a trace (Parquet row
groups, or a byte range of JSON Lines) read into one numpy array per variable of the
envelope being replayed.

Encoding (what `decide_batch` reads): real and int readings as float64, NaN where the
reading is unusable (missing, not a number); enum readings as int8 codes of the replayed
envelope's values, -1 where unusable; bool readings as bool arrays, with the rows where the
reading is unusable kept aside (`bad_bool`), since a bool column has no spare value. A
reading is judged exactly as `Envelope.decide` judges it: where the fast readers cannot be
sure (a JSON Lines block with mixed types, nested state objects, a Parquet value kept in
`state_other`), the rows are read one by one with `state.reading_problem`.

JSON Lines is parsed by pyarrow's C++ reader when pyarrow is installed (blocks it cannot
type fall back to `json.loads`), else line by line."""
from __future__ import annotations

import gc
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import StateError
from ..members import fold
from ..state import flatten, reading_problem
from ..trace import TraceError

SLICE_ROWS = 131_072               # Parquet rows per task (whole row groups)
SLICE_BYTES = 48 << 20             # JSON Lines bytes per task


@dataclass(frozen=True)
class Slice:
    """A piece of one trace: Parquet row groups [start, stop), or JSON Lines bytes."""
    trace: int
    path: str
    kind: str                       # "parquet" | "jsonl"
    start: int
    stop: int
    last: bool = False              # the trace's final slice (a torn last line may end it)
    recording: bool = False         # the whole trace, stepped through one controller


@dataclass
class Columns:
    n: int
    t: np.ndarray
    values: dict[str, np.ndarray]
    bad_bool: dict[str, np.ndarray]
    requests: list                   # distinct recorded requests (None = nominal)
    request_code: np.ndarray         # index into requests, per row
    words: list                      # distinct recorded behaviours
    recorded: np.ndarray             # index into words, per row
    ignored: set = field(default_factory=set)
    warnings: list = field(default_factory=list)
    state_of: object = None          # row -> recorded state (dict), for explanations
    members: dict = field(default_factory=dict)   # padded member columns (decide_batch's layout)
    exact: np.ndarray | None = None  # rows decided one by one with Envelope.decide


def have_pyarrow() -> bool:
    import importlib.util
    return importlib.util.find_spec("pyarrow") is not None


def live_collections(spec) -> dict:
    """The collections a state of this spec lists (none for an instance spec)."""
    return spec.collections if getattr(spec, "layout", None) is None else {}


def kept_key(spec, key: str) -> bool:
    """Whether a recorded state key is read by `spec`: a variable, a member list, a flat
    member key, or the tick's time `t` (never listed as ignored)."""
    if key in spec.variables or key == "t":
        return True
    colls = live_collections(spec)
    return key in colls or ("[" in key and key.split("[", 1)[0] in colls)


def member_columns(spec, lists: dict[str, list]) -> tuple[dict, np.ndarray]:
    """(decide_batch's padded member columns, rows to decide one by one) from each row's
    member list (None: absent). An unusable list (too many members, a repeated id, not a
    list) gets the count -1, so the batch judges it a bad reading, as `decide` does; real,
    int and enum fields are object columns, each reading judged as `decide` judges it. A
    bool column has no spare value for a bad reading: a row with a present member's bad
    bool field is left to `Envelope.decide` (the second item)."""
    from ..members import list_problem
    out, exact = {}, set()
    for cname, rows in lists.items():
        coll = spec.collections[cname]
        n = len(rows)
        counts = np.zeros(n, dtype=np.int64)
        width = min(max((len(ws) for ws in rows if ws.__class__ is list), default=0), coll.max)
        fields = {f: np.zeros((n, width), dtype=bool) if v.type.kind == "bool"
                  else np.full((n, width), None, dtype=object) for f, v in coll.fields.items()}
        bools = {f for f, v in coll.fields.items() if v.type.kind == "bool"}
        for i, ws in enumerate(rows):
            if ws is None and coll.absent == "empty":
                continue
            if list_problem(spec, cname, ws):
                counts[i] = -1
                continue
            counts[i] = len(ws)
            for j, m in enumerate(ws):
                for f, col in fields.items():
                    x = m.get(f)
                    if f in bools and x is not True and x is not False:
                        exact.add(i)
                    else:
                        col[i, j] = x
        out[cname] = counts
        out.update({f"{cname}.{f}": a for f, a in fields.items()})
    return out, np.array(sorted(exact), dtype=np.intp)


# planning -------------------------------------------------------------------------------
def plan_recordings(paths: list[str]) -> list[Slice]:
    """One slice a trace, whole: a spec with memory steps one controller through it."""
    from ..trace import open_trace
    out = []
    for i, p in enumerate(paths):
        open_trace(p)
        kind = "parquet" if str(p).lower().endswith(".parquet") else "jsonl"
        out.append(Slice(i, str(p), kind, 0, 0, True, recording=True))
    return out


def plan(paths: list[str], *, rows: int = SLICE_ROWS, size: int = SLICE_BYTES) -> list[Slice]:
    """Slices of every trace, in trace order; opens each trace's header first (TraceError
    for a file that is not a trace)."""
    from ..trace import open_trace
    out = []
    for i, p in enumerate(paths):
        tr = open_trace(p)
        if str(p).lower().endswith(".mcap"):                  # read whole (fleet/mcap_trace.py)
            out.append(Slice(i, str(p), "mcap", 0, 0, True))
        elif str(p).lower().endswith(".parquet"):
            f = tr.file()
            groups = [f.metadata.row_group(g).num_rows for g in range(f.num_row_groups)]
            a, acc = 0, 0
            for g, n in enumerate(groups):
                acc += n
                if acc >= rows or g == len(groups) - 1:
                    out.append(Slice(i, str(p), "parquet", a, g + 1, g == len(groups) - 1))
                    a, acc = g + 1, 0
            if not groups:
                out.append(Slice(i, str(p), "parquet", 0, 0, True))
        else:
            with open(p, "rb") as fh:
                fh.readline()
                begin = fh.tell()
            end = Path(p).stat().st_size
            a = begin
            while True:
                b = min(end, a + size)
                out.append(Slice(i, str(p), "jsonl", a, b, b >= end))
                if b >= end:
                    break
                a = b
    return out


# reading --------------------------------------------------------------------------------
def read_slice(s: Slice, spec) -> Columns:
    if s.kind == "parquet":
        return _parquet(s, spec)
    if s.kind == "mcap":
        from .mcap_trace import read_columns
        return read_columns(s, spec)
    return _jsonl(s, spec)


def _parquet(s: Slice, spec) -> Columns:
    from .columnar import reading
    with reading(s.path):
        return _parquet_columns(s, spec)


def _parquet_columns(s: Slice, spec) -> Columns:
    import pyarrow.parquet as pq
    from .columnar import MEMBERS, STATE, read_meta
    meta = read_meta(Path(s.path))
    recorded_vars = set(meta.get("variables", {}))
    f = pq.ParquetFile(s.path)
    names = set(f.schema_arrow.names)
    colls = [c for c in live_collections(spec) if MEMBERS + c in names]
    want = ["t", "request", "behaviour", "state_other"] + [
        STATE + v for v in spec.variables if STATE + v in names] + [MEMBERS + c for c in colls]
    if s.stop > s.start:
        table = f.read_row_groups(list(range(s.start, s.stop)), columns=want, use_threads=False)
    else:
        table = f.schema_arrow.empty_table().select(want)
    n = table.num_rows
    cols = _Builder(spec, n)
    for v in spec.variables:
        if STATE + v in names:
            cols.from_arrow(v, table.column(STATE + v))
    lists = {c: [None if ws is None else [{k: x for k, x in m.items() if x is not None} for m in ws]
                 for ws in table.column(MEMBERS + c).to_pylist()] for c in colls}
    lists.update({c: [None] * n for c in live_collections(spec) if c not in lists})
    other = table.column("state_other")
    if other.null_count < n:
        for i in np.flatnonzero(other.is_valid().to_numpy(zero_copy_only=False)):
            for v, x in json.loads(other[int(i)].as_py()).items():
                if v in spec.variables:
                    cols.set(v, int(i), x)
                elif v in lists:
                    lists[v][int(i)] = x
    reqs, code = _codes(table.column("request"))
    out = cols.finish(table.column("t").to_numpy(), reqs, code, *_codes(table.column("behaviour")))
    if lists:
        out.members, out.exact = member_columns(spec, lists)
    foreign = [c for c in meta.get("collections", {}) if c not in live_collections(spec) and MEMBERS + c in names]
    if foreign:                      # a collection SPEC lacks is ignored where a tick lists members
        listed = f.read_row_groups(list(range(s.start, s.stop)), columns=[MEMBERS + c for c in foreign],
                                   use_threads=False) if s.stop > s.start else None
        recorded_vars |= {c for c in foreign if listed is not None
                          and listed.column(MEMBERS + c).null_count < listed.num_rows}
    out.ignored = {v for v in recorded_vars if not kept_key(spec, v)}

    def state_of(i: int) -> dict:
        row = table.slice(i, 1).to_pylist()[0]
        st = {k[len(STATE):]: x for k, x in row.items() if k.startswith(STATE) and x is not None}
        st.update({c: ws[i] for c, ws in lists.items() if ws[i] is not None})
        if row.get("state_other"):
            st.update(json.loads(row["state_other"]))
        return st
    out.state_of = state_of
    return out


def _bounds(s: Slice) -> tuple[int, int]:
    """[a, b): the bytes of the lines whose first byte lies in [s.start, s.stop)."""
    with open(s.path, "rb") as f:
        def line_start(pos: int) -> int:
            if pos <= 0:
                return 0
            f.seek(pos - 1)
            if f.read(1) != b"\n":
                f.readline()
            return f.tell()
        a = line_start(s.start)
        if a >= s.stop:
            return a, a
        return a, max(a, line_start(s.stop))


def _span(s: Slice) -> tuple[int, bytes]:
    """(offset, bytes) of the slice's lines."""
    a, b = _bounds(s)
    with open(s.path, "rb") as f:
        f.seek(a)
        return a, f.read(b - a)


def _jsonl(s: Slice, spec) -> Columns:
    if have_pyarrow():
        import pyarrow as pa
        a, b = _bounds(s)
        mm = pa.memory_map(s.path)
        mm.seek(a)
        buf = mm.read_buffer(b - a)                 # a view of the mapped file, no copy
    else:
        a, buf = _span(s)
    warnings = []
    if s.last and len(buf) and bytes(buf[len(buf) - 1:]) != b"\n":
        whole = bytes(buf)
        cut = whole.rfind(b"\n") + 1
        try:
            json.loads(whole[cut:])
        except (json.JSONDecodeError, UnicodeDecodeError):
            warnings.append(f"{s.path}: torn last record ignored (the writer stopped mid-line)")
            buf = buf[:cut]
    fast = have_pyarrow() and len(buf) and not live_collections(spec)
    out = _jsonl_arrow(buf, spec) if fast else None
    if out is None:
        out = _jsonl_lines(bytes(buf), spec, s.path, a)
    out.warnings += warnings
    return out


def _jsonl_arrow(buf, spec) -> Columns | None:
    """pyarrow's JSON reader with the replayed envelope's state typed; None when the block
    needs the exact line-by-line reading (mixed types, nested objects, odd records).

    Only t, state, request and behaviour are built (the rest of each record is skipped).
    Each group name (`human` of `human.x`) is declared a string, so that a nested state
    object fails the typed reading and goes to the exact one, which flattens it. State keys
    that name no variable are skipped; `ignored` lists those of the slice's first record."""
    import pyarrow as pa
    import pyarrow.json as pj
    kinds = {"real": pa.float64(), "int": pa.float64(), "bool": pa.bool_(), "enum": pa.string()}
    groups = dict.fromkeys(v.split(".", 1)[0] for v in spec.variables)
    state = pa.struct([(n, kinds[v.type.kind]) for n, v in spec.variables.items()]
                      + [(g, pa.string()) for g in groups if g not in spec.variables])
    schema = pa.schema([("t", pa.float64()), ("state", state), ("request", pa.string()),
                        ("behaviour", pa.string())])
    try:
        table = pj.read_json(pa.BufferReader(buf), read_options=pj.ReadOptions(block_size=1 << 22),
                             parse_options=pj.ParseOptions(explicit_schema=schema,
                                                           unexpected_field_behavior="ignore"))
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        return None
    n = table.num_rows
    if n == 0:
        return None
    st = table.column("state")
    if st.null_count or table.column("t").null_count or table.column("behaviour").null_count:
        return None                                 # a record without its state / t / decision
    st = st.combine_chunks()
    cols = _Builder(spec, n)
    for v in spec.variables:
        cols.from_arrow(v, st.field(v))
    reqs, code = _codes(table.column("request"))
    out = cols.finish(table.column("t").to_numpy(), reqs, code, *_codes(table.column("behaviour")))
    first = bytes(buf[:4096])
    line = first.split(b"\n", 1)[0] if b"\n" in first else bytes(buf).split(b"\n", 1)[0]
    try:
        out.ignored = {k for k in json.loads(line)["state"] if not kept_key(spec, k)}
    except (ValueError, KeyError, TypeError):
        out.ignored = set()

    def state_of(i: int) -> dict:
        return {k: x for k, x in st[i].as_py().items() if x is not None and k in spec.variables}
    out.state_of = state_of
    return out


def _jsonl_lines(buf: bytes, spec, path: str, offset: int) -> Columns:
    """The exact reader: json.loads a line, each reading judged as Envelope.decide judges it."""
    ts, states, requests, behaviours = [], [], [], []
    ignored = set()
    variables = spec.variables
    colls = live_collections(spec)
    paused = gc.isenabled()
    gc.disable()                     # many small dicts kept alive: no collections meanwhile
    try:
        for k, line in enumerate(buf.splitlines()):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError):
                raise TraceError(f"{path}:{_line_of(path, offset, k)}: corrupt record (not JSON)") from None
            if not isinstance(rec, dict) or not isinstance(rec.get("state"), dict) \
                    or not isinstance(rec.get("behaviour"), str) or not _number(rec.get("t")):
                raise TraceError(f"{path}:{_line_of(path, offset, k)}: not a trace record "
                                 "(needs t, state, behaviour)")
            st = rec["state"]
            if dict in map(type, st.values()):
                try:
                    st = flatten(st)
                except Exception as e:                 # a reading given twice
                    raise TraceError(f"{path}:{_line_of(path, offset, k)}: {e}") from None
            for key in st:
                if key not in variables and not kept_key(spec, key):
                    ignored.add(key)
            if colls and any("[" in key for key in st):
                try:
                    st = fold(spec, st, f"{path}:{_line_of(path, offset, k)}")
                except StateError as e:
                    raise TraceError(str(e)) from None
            ts.append(float(rec["t"]))
            states.append(st)
            requests.append(rec.get("request"))
            behaviours.append(rec["behaviour"])
    finally:
        if paused:
            gc.enable()
    cols = _Builder(spec, len(states))
    for name in variables:
        cols.column(name, [st.get(name) for st in states])
    reqs, code = _index(requests)
    words, recorded = _index(behaviours)
    out = cols.finish(np.array(ts, dtype=float), reqs, code, words, recorded)
    if colls:
        out.members, out.exact = member_columns(spec, {c: [st.get(c) for st in states] for c in colls})
    out.ignored = ignored
    out.state_of = lambda i: dict(states[i])
    return out


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _line_of(path: str, offset: int, k: int) -> int:
    """The 1-based line number, in the file, of line k of the lines starting at offset."""
    with open(path, "rb") as f:
        return f.read(offset).count(b"\n") + k + 1


def _index(values: list) -> tuple[list, np.ndarray]:
    """(distinct values, index of each value), first-seen order."""
    words = list(dict.fromkeys(values))
    if len(words) == 1:
        return words, np.zeros(len(values), dtype=np.int32)
    at = {w: j for j, w in enumerate(words)}
    return words, np.array([at[v] for v in values], dtype=np.int32)


def _codes(col) -> tuple[list, np.ndarray]:
    """(distinct values, index per row) of an Arrow string column; a null is the value None."""
    import pyarrow as pa
    import pyarrow.compute as pc
    if isinstance(col, pa.ChunkedArray):
        if pa.types.is_dictionary(col.type):
            col = col.unify_dictionaries()
        col = col.combine_chunks()
    if pa.types.is_null(col.type):
        return [None], np.zeros(len(col), dtype=np.int32)
    if not pa.types.is_dictionary(col.type):
        col = pc.dictionary_encode(col)
    words = col.dictionary.to_pylist()
    idx = pc.fill_null(col.indices, len(words)).to_numpy(zero_copy_only=False).astype(np.int32)
    return words + [None], idx


class _Builder:
    """Fills the replayed envelope's columns (see the module docstring for the encoding)."""

    def __init__(self, spec, n: int):
        self.spec, self.n = spec, n
        self.values: dict[str, np.ndarray] = {}
        self.bad: dict[str, np.ndarray] = {}

    def _unusable(self, name: str) -> None:
        """The column of a variable with no usable reading yet (every row unusable)."""
        kind = self.spec.variables[name].type.kind
        if kind in ("real", "int"):
            self.values[name] = np.full(self.n, np.nan)
        elif kind == "bool":
            self.values[name] = np.zeros(self.n, dtype=bool)
            self.bad[name] = np.ones(self.n, dtype=bool)
        else:
            self.values[name] = np.full(self.n, -1, dtype=np.int8)

    def _writable(self, name: str) -> np.ndarray:
        if name not in self.values:
            self._unusable(name)
        arr = self.values[name]
        if not arr.flags.writeable:                 # a zero-copy view of an Arrow column
            arr = self.values[name] = arr.copy()
        if name in self.bad and not self.bad[name].flags.writeable:
            self.bad[name] = self.bad[name].copy()
        return arr

    def from_arrow(self, name: str, col) -> None:
        import pyarrow as pa
        import pyarrow.compute as pc
        var = self.spec.variables[name]
        kind = var.type.kind
        chunks = col.chunks if hasattr(col, "chunks") else [col]
        parts, bads = [], []
        for c in chunks:
            typ = c.type
            if kind in ("real", "int"):
                if pa.types.is_integer(typ) or pa.types.is_floating(typ):
                    parts.append(c.cast(pa.float64()).to_numpy(zero_copy_only=False))
                else:
                    parts.append(np.full(len(c), np.nan))
            elif kind == "bool":
                if pa.types.is_boolean(typ):
                    parts.append(c.fill_null(False).to_numpy(zero_copy_only=False))
                    bads.append(~c.is_valid().to_numpy(zero_copy_only=False))
                else:
                    parts.append(np.zeros(len(c), dtype=bool))
                    bads.append(np.ones(len(c), dtype=bool))
            else:
                if pa.types.is_dictionary(typ) and pa.types.is_string(typ.value_type):
                    words, idx = c.dictionary.to_pylist(), c.indices
                elif pa.types.is_string(typ) or pa.types.is_large_string(typ):
                    enc = c.dictionary_encode()
                    words, idx = enc.dictionary.to_pylist(), enc.indices
                else:
                    parts.append(np.full(len(c), -1, dtype=np.int8))
                    continue
                lookup = np.array([var.type.values.index(w) if w in var.type.values else -1
                                   for w in words] + [-1], dtype=np.int8)
                ix = pc.fill_null(idx, len(words)).to_numpy(zero_copy_only=False)
                parts.append(lookup[ix])
        if not parts:
            self._unusable(name)
            return
        self.values[name] = np.concatenate(parts) if len(parts) > 1 else parts[0]
        if kind == "bool":
            self.bad[name] = np.concatenate(bads) if len(bads) > 1 else bads[0]

    def column(self, name: str, xs: list) -> None:
        """Readings of one variable, judged exactly as Envelope.decide judges them (a quick
        test passes the plainly good ones; every other goes to state.reading_problem)."""
        var = self.spec.variables[name]
        kind = var.type.kind
        out = self._writable(name)
        if kind in ("real", "int"):
            lo, hi = var.range
            plain = float if kind == "real" else int
            for i, x in enumerate(xs):
                if x.__class__ is plain and lo <= x <= hi or reading_problem(var, x) is None:
                    out[i] = x
        elif kind == "bool":
            vals, bad = out, self.bad[name]
            for i, x in enumerate(xs):
                if x is True or x is False:
                    vals[i], bad[i] = x, False
        else:
            code = {w: j for j, w in enumerate(var.type.values)}
            for i, x in enumerate(xs):
                if x.__class__ is str and x in code:
                    out[i] = code[x]

    def set(self, name: str, i: int, x) -> None:
        """One reading, judged exactly as Envelope.decide judges it."""
        var = self.spec.variables[name]
        ok = reading_problem(var, x) is None
        kind = var.type.kind
        self._writable(name)
        if kind in ("real", "int"):
            self.values[name][i] = float(x) if ok else np.nan
        elif kind == "bool":
            self.values[name][i] = bool(x) if ok else False
            self.bad[name][i] = not ok
        else:
            self.values[name][i] = var.type.values.index(x) if ok else -1

    def finish(self, t, requests, code, words, recorded) -> Columns:
        for name in self.spec.variables:
            if name not in self.values:
                self._unusable(name)
        bad = {k: m for k, m in self.bad.items() if m.any()}
        return Columns(self.n, np.asarray(t, dtype=float), self.values, bad, requests, code,
                       words, recorded)
