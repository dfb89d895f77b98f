"""`replay`: re-decide every recorded tick, with its recorded request, under an envelope, and
say which decisions change, what binds, and how close each constraint came.

Traces are cut into slices (Parquet row groups, JSON Lines byte ranges); each slice is read
into columns and decided with `Envelope.decide_batch`, one batch per recorded request. The
slices run on local threads (numpy and pyarrow release the GIL, so every core works) or,
with a scheduler address, as tasks on a Dask cluster, which needs the traces at the same
paths on its workers. Each slice's answer is merged in trace order whatever order the
slices finish in, so both ways give the same answer."""
from __future__ import annotations

import hashlib
import os
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .columns import Columns, Slice, kept_key, plan, plan_recordings, read_slice
from .errors import ReplayError


@dataclass
class Partial:
    """One slice's answer, mergeable in trace order."""
    trace: int
    start: int
    ticks: int
    changes: list[dict]
    binding: np.ndarray                  # ticks each constraint binds, spec order
    mins: list                           # per constraint: (margin, row, t) or None
    undefined: np.ndarray                # ticks each margin is not finite (fail-safe)
    ignored: set = field(default_factory=set)
    warnings: list = field(default_factory=list)
    explain: list = field(default_factory=list)     # (row, state, request) of first changes


def decide_columns(env, cols: Columns, path: str = "") -> tuple[np.ndarray, dict, dict]:
    """Decide every row: (behaviour index into spec.behaviours, margins{c: array},
    binding{c: bool array}).

    The constraints are evaluated once by `decide_batch` for all rows (once per pattern of
    unusable bool readings, which must be left out of the columns); the recorded request
    only picks the fallback chain, which is walked over `permitted` exactly as
    `decide_batch(request=...)` walks it."""
    spec = env.spec
    n = cols.n
    names = list(spec.behaviours)
    bindex = {b: i for i, b in enumerate(names)}
    cids = list(env.constraint_ids)
    for r in cols.requests:
        if r is not None and r not in spec.behaviours:
            if (cols.request_code == cols.requests.index(r)).any():
                raise ReplayError(f"{path}: the trace records requests for {r!r}, which envelope "
                                  f"{env.id!r} does not have (behaviours: {', '.join(names)})")
    if n == 0:
        return (np.zeros(0, dtype=np.int16), {c: np.zeros(0) for c in cids},
                {c: np.zeros(0, dtype=bool) for c in cids})
    badvars = list(cols.bad_bool)
    if badvars:
        key = np.zeros(n, dtype=np.int64)
        for v in badvars:
            key = key * 2 + cols.bad_bool[v]
        patterns, inverse = np.unique(key, return_inverse=True)
    else:
        patterns, inverse = np.zeros(1, dtype=np.int64), None
    whole = len(patterns) == 1
    now = np.zeros(n, dtype=np.int16)
    margins = {} if whole else {c: np.empty(n) for c in cids}
    binding = {c: np.zeros(n, dtype=bool) for c in cids}
    for g, pattern in enumerate(patterns.tolist()):
        rows = None if whole else np.flatnonzero(inverse == g)
        dropped = {badvars[len(badvars) - 1 - j] for j in range(len(badvars)) if pattern >> j & 1}
        sub = {v: (a if rows is None else a[rows]) for v, a in cols.values.items() if v not in dropped}
        sub.update({k: (a if rows is None else a[rows]) for k, a in cols.members.items()})
        bd = env.decide_batch(sub)
        code = cols.request_code if rows is None else cols.request_code[rows]
        here = np.zeros(len(bd), dtype=np.int16)
        bind = {c: np.zeros(len(bd), dtype=bool) for c in cids}
        present = np.unique(code) if len(cols.requests) > 1 else np.zeros(1, dtype=np.int64)
        for rc in present.tolist():
            request = cols.requests[rc]
            sel = None if len(present) == 1 else code == rc
            chain = spec.chain(spec.nominal if request is None else request)
            pos = np.full(len(bd), len(chain), dtype=np.intp)
            for i in range(len(chain) - 1, -1, -1):
                pos[bd.permitted[chain[i]]] = i
            if sel is not None:
                pos = np.where(sel, pos, -1)
            lookup = np.array([bindex[b] for b in chain + [spec.terminal]] + [0], dtype=np.int16)
            here = lookup[pos] if sel is None else np.where(sel, lookup[pos], here)
            for i in range(1, len(chain) + 1):
                at = pos == i
                if not at.any():
                    continue
                for c in spec.behaviours[chain[i - 1]].requires:
                    bind[c] |= at & ~bd.holds[c]
        if whole:
            now, margins, binding = here, dict(bd.margins), bind
        else:
            now[rows] = here
            for c in cids:
                margins[c][rows] = bd.margins[c]
                binding[c][rows] = bind[c]
    if cols.exact is not None and len(cols.exact):
        _decide_rows(env, cols, now, margins, binding)
    return now, margins, binding


def _decide_rows(env, cols: Columns, now, margins: dict, binding: dict) -> None:
    """Rows the batch cannot hold exactly, decided one by one (written into the arrays)."""
    bindex = {b: i for i, b in enumerate(env.spec.behaviours)}
    margins.update({c: np.array(m, dtype=float) for c, m in margins.items()})
    for r in cols.exact.tolist():
        st = {k: v for k, v in cols.state_of(r).items() if k != "t" and kept_key(env.spec, k)}
        d = env.decide(st, request=cols.requests[cols.request_code[r]])
        now[r] = bindex[d.behaviour]
        for c, m in zip(d.ids, d.values):
            margins[c][r] = m
            binding[c][r] = c in d.binding


def replay_columns(env, cols: Columns, trace: int, start: int, path: str, explain: int = 0) -> Partial:
    spec = env.spec
    names = list(spec.behaviours)
    cids = list(env.constraint_ids)
    now, margins, binding = decide_columns(env, cols, path)
    bindex = {b: i for i, b in enumerate(names)}
    rec = np.array([bindex.get(w, -1) for w in cols.words] or [-1], dtype=np.int16)[cols.recorded] \
        if cols.n else np.zeros(0, dtype=np.int16)
    changed = np.flatnonzero(rec != now)
    bits = np.zeros(cols.n, dtype=np.int64) if len(cids) < 63 else None
    if bits is not None:
        for j, c in enumerate(cids):
            bits |= binding[c].astype(np.int64) << j
    lists: dict[int, list[str]] = {}
    changes = []
    t = cols.t
    for r in changed.tolist():
        if bits is not None:
            b = int(bits[r])
            ids = lists.get(b)
            if ids is None:
                ids = lists[b] = [c for j, c in enumerate(cids) if b >> j & 1]
        else:
            ids = [c for c in cids if binding[c][r]]
        changes.append({"trace": path, "t": float(t[r]), "recorded": cols.words[cols.recorded[r]],
                        "now": names[now[r]], "binding": list(ids),
                        "request": cols.requests[cols.request_code[r]], "tick": r})
    mins, undefined = [], np.zeros(len(cids), dtype=np.int64)
    for j, c in enumerate(cids):
        m = margins[c]
        if cols.n and np.isfinite(m.min()) and np.isfinite(m.max()):
            r = int(np.argmin(m))                   # every margin finite: the common case
        else:
            finite = np.isfinite(m)
            undefined[j] = cols.n - int(finite.sum())
            if not finite.any():
                mins.append(None)
                continue
            r = int(np.argmin(np.where(finite, m, np.inf)))
        mins.append((float(m[r]), r, float(t[r])))
    part = Partial(trace, start, cols.n, changes,
                   np.array([int(binding[c].sum()) for c in cids], dtype=np.int64), mins, undefined,
                   set(cols.ignored), list(cols.warnings))
    for ch in changes[:explain]:
        st = {k: v for k, v in cols.state_of(ch["tick"]).items() if k in spec.variables}
        part.explain.append((ch["tick"], st, ch["request"]))
    return part


def replay_slice(env, s: Slice, explain: int = 0) -> Partial:
    if s.recording:
        from .recording import replay_recording
        return replay_recording(env, s, explain)
    return replay_columns(env, read_slice(s, env.spec), s.trace, s.start, s.path, explain)


# where slices run -------------------------------------------------------------------------
_ENVELOPES: dict[str, object] = {}


def _envelope_from(text: str, name: str):
    """The envelope of a spec's text, loaded once per process (Dask workers)."""
    key = hashlib.sha256(text.encode()).hexdigest()
    env = _ENVELOPES.get(key)
    if env is None:
        from ..envelope import Envelope
        from ..loader import load_text
        env = _ENVELOPES[key] = Envelope(load_text(text, name))
    return env


def dask_task(text: str, name: str, digest: str, s: Slice, explain: int) -> Partial:
    """One slice on a Dask worker, under the envelope the client loaded (same digest)."""
    env = _envelope_from(text, name)
    if env.digest != digest:
        raise ReplayError(f"{name}: a Dask worker loads this spec with digest {env.digest[:12]}, "
                          f"not {digest[:12]} as here: are the workers' certexplain the same?")
    return replay_slice(env, s, explain)


def run_local(env, slices: list[Slice], explain: int = 0, workers: int | None = None,
              progress=None) -> list[Partial]:
    workers = min(workers or os.cpu_count() or 1, len(slices))
    out = []
    if workers <= 1:
        for s in slices:
            out.append(replay_slice(env, s, explain))
            if progress:
                progress(out[-1].ticks)
        return out
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(replay_slice, env, s, explain) for s in slices]
        for f in as_completed(futures):
            out.append(f.result())
            if progress:
                progress(out[-1].ticks)
    return out


def run_dask(address: str, text: str, name: str, digest: str, slices: list[Slice],
             explain: int = 0, progress=None, client=None) -> list[Partial]:
    from .errors import need
    need("distributed", "fleet", "replay on a Dask cluster")
    from distributed import Client
    from distributed import as_completed as dask_completed
    own = client is None
    if own:
        _reachable(address)
        try:
            client = Client(address, timeout="10s")
        except (OSError, TimeoutError, ValueError) as e:
            raise ReplayError(f"cannot reach the Dask scheduler at {address}: {e}") from None
    try:
        futures = [client.submit(dask_task, text, name, digest, s, explain, pure=False) for s in slices]
        out = []
        for f in dask_completed(futures):
            out.append(f.result())
            if progress:
                progress(out[-1].ticks)
        return out
    finally:
        if own:
            client.close()


def _reachable(address: str) -> None:
    """Fail at once, not after the client's timeout, when nothing listens at a TCP address."""
    import socket
    from urllib.parse import urlsplit
    url = urlsplit(address if "://" in address else f"tcp://{address}")
    if url.scheme not in ("tcp", "tls") or url.hostname is None or url.port is None:
        return
    try:
        socket.create_connection((url.hostname, url.port), timeout=5).close()
    except OSError as e:
        raise ReplayError(f"cannot reach the Dask scheduler at {address}: {e.strerror or e}") from None


# the answer -------------------------------------------------------------------------------
@dataclass
class ReplayResult:
    envelope: dict
    ticks: int
    traces: list[str]
    changes: list[dict]
    binding_counts: dict[str, int]
    min_margins: dict[str, dict]
    undefined: dict[str, int]
    recordings: list[dict]
    ignored: list[str]
    warnings: list[str]

    def episodes(self) -> list[dict]:
        """Runs of consecutive changed ticks of one trace with the same change and binding."""
        out: list[dict] = []
        for c in self.changes:
            e = out[-1] if out else None
            if (e is not None and e["trace"] == c["trace"] and e["last_tick"] + 1 == c["tick"]
                    and (e["recorded"], e["now"], e["binding"]) == (c["recorded"], c["now"], c["binding"])):
                e.update(to=c["t"], last_tick=c["tick"], ticks=e["ticks"] + 1)
            else:
                out.append({"trace": c["trace"], "from": c["t"], "to": c["t"], "ticks": 1,
                            "recorded": c["recorded"], "now": c["now"], "binding": c["binding"],
                            "last_tick": c["tick"]})
        for e in out:
            del e["last_tick"]
        return out

    def to_json(self) -> dict:
        return {"envelope": self.envelope, "ticks": self.ticks, "traces": len(self.traces),
                "changed": len(self.changes), "changes": self.changes, "episodes": self.episodes(),
                "binding_counts": self.binding_counts, "min_margins": self.min_margins,
                "undefined_margins": self.undefined, "recordings": self.recordings,
                "ignored_variables": self.ignored, "warnings": self.warnings}


def merge(env, paths: list[str], parts: list[Partial], headers: list[dict]) -> ReplayResult:
    """Combine slice answers in trace order (ties of minimum margins: the earliest tick)."""
    parts = sorted(parts, key=lambda p: (p.trace, p.start))
    cids = list(env.constraint_ids)
    changes, ignored, warnings = [], set(), []
    binding = np.zeros(len(cids), dtype=np.int64)
    undefined = np.zeros(len(cids), dtype=np.int64)
    best: list = [None] * len(cids)
    per = [{"trace": p, "ticks": 0, "changed": 0, "envelope": h.get("envelope"),
            "version": h.get("version"), "digest": h.get("digest")} for p, h in zip(paths, headers)]
    for p in parts:
        before = per[p.trace]["ticks"]
        per[p.trace]["ticks"] += p.ticks
        per[p.trace]["changed"] += len(p.changes)
        for ch in p.changes:                       # tick: from the slice's row to the trace's
            ch["trace"] = paths[p.trace]
            ch["tick"] += before
        changes += p.changes
        binding += p.binding
        undefined += p.undefined
        ignored |= p.ignored
        warnings += p.warnings
        for j, m in enumerate(p.mins):
            if m is None:
                continue
            cand = (m[0], p.trace, p.start, m[1], m[2])
            if best[j] is None or cand[:4] < best[j][:4]:
                best[j] = cand
    for rec in per:
        if rec["envelope"] != env.id:
            warnings.append(f"{rec['trace']}: recorded under envelope {rec['envelope']!r}, "
                            f"replayed under {env.id!r}")
    mins = {c: ({"margin": b[0], "trace": paths[b[1]], "t": b[4]} if b is not None
                else {"margin": None, "trace": None, "t": None}) for c, b in zip(cids, best)}
    return ReplayResult({"id": env.id, "version": env.version, "digest": env.digest},
                        sum(r["ticks"] for r in per), list(paths), changes,
                        {c: int(x) for c, x in zip(cids, binding)}, mins,
                        {c: int(x) for c, x in zip(cids, undefined) if x}, per,
                        sorted(ignored), warnings)


def has_memory(env) -> bool:
    """Whether the envelope's controller keeps a memory (a spec with time operators)."""
    return getattr(env, "temporal", None) is not None


def replay(env, paths: list[str], *, scheduler: str | None = None, explain: int = 0,
           spec_text: str | None = None, spec_name: str = "<spec>", progress=None,
           workers: int | None = None, client=None, slices: list[Slice] | None = None) -> ReplayResult:
    """Replay the traces under `env`; on the Dask cluster at `scheduler` when given (the
    workers load the spec from `spec_text`). The first `explain` changes get a why."""
    from ..trace import TraceError, open_trace
    for p in paths:
        if Path(p).exists() and not Path(p).is_file():
            raise TraceError(f"{p}: not a trace file")
    paths = [str(Path(p).resolve()) if scheduler or client else str(p) for p in paths]
    headers = [open_trace(p).header for p in paths]
    if slices is None:
        slices = plan_recordings(paths) if has_memory(env) else plan(paths)
    if progress:
        progress.total(len(slices))
    if scheduler or client:
        if spec_text is None:
            raise ReplayError("a Dask replay needs the spec's text")
        parts = run_dask(scheduler, spec_text, spec_name, env.digest, slices, explain, progress, client)
    else:
        parts = run_local(env, slices, explain, workers, progress)
    result = merge(env, paths, parts, headers)
    if explain:
        _explain(env, result, parts, explain)
    return result


def _explain(env, result: ReplayResult, parts: list[Partial], n: int) -> None:
    """A why (under the replayed envelope) for each of the first n changed ticks."""
    states = [(p.trace, p.start, row, st, req) for p in sorted(parts, key=lambda p: (p.trace, p.start))
              for row, st, req in p.explain]
    for ch, (_, _, _, st, req) in zip(result.changes[:n], states):
        ch["why"] = env.why(st, request=req).to_json()
