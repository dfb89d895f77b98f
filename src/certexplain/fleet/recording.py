"""Replay of one recording under an envelope with memory: one controller stepped through
the trace's records in order, so `held_for`, `within`, `rate` and `previous_decision`
see the run's history, recomputed under the replayed envelope (the recorded memory is not
taken on trust).

A trace holds one recording, or several when a controller was restarted while writing it:
a record whose memory says the clock has not started (`clock.started` false) after one
whose clock had started begins a new recording, and the controller is reset there. A
record's state without its own `t` is read at the record's time."""
from __future__ import annotations

import json
import math

import numpy as np

from ..errors import StateError
from ..state import flatten
from ..trace import TraceError, open_trace
from .columns import Slice, kept_key
from .errors import ReplayError


def restarts(prev: dict | None, rec: dict) -> bool:
    """Whether `rec` is the first tick of a new recording (after `prev`)."""
    a = prev.get("memory") if prev is not None else None
    b = rec.get("memory")
    return (a.__class__ is dict and b.__class__ is dict
            and a.get("clock.started") is True and b.get("clock.started") is False)


def ticks(trace):
    """The records a replay reads (t, state, request, behaviour, and the memory's clock for
    restarts): every record of a JSON Lines trace, shape-checked; of a Parquet trace only
    those columns, read a row group at a time."""
    from .columnar import ParquetTrace
    if not isinstance(trace, ParquetTrace):
        yield from trace
        return
    from .columnar import MEMBERS, MEMORY, STATE, reading
    f = trace.file()
    names = f.schema_arrow.names
    svars = [n for n in names if n.startswith(STATE)]
    lists = [n for n in names if n.startswith(MEMBERS)]
    clock = MEMORY in names and "clock.started" in [x.name for x in f.schema_arrow.field(MEMORY).type]
    want = ["t", "request", "behaviour"] + svars + lists + \
        [n for n in ("state_other",) if n in names] + ([MEMORY] if clock else [])
    row = 0
    for g in range(f.num_row_groups):
        with reading(trace.path):
            table = f.read_row_group(g, columns=want)
            cols = {n: table.column(n).to_pylist() for n in want if n != MEMORY}
            started = (table.column(MEMORY).combine_chunks().field("clock.started").to_pylist()
                       if clock else None)
        keys = [(n[len(STATE):], cols[n]) for n in svars]
        members = [(n[len(MEMBERS):], cols[n]) for n in lists]
        other = cols.get("state_other")
        for i, t in enumerate(cols["t"]):
            state = {k: c[i] for k, c in keys if c[i] is not None}
            for cname, c in members:
                if c[i] is not None:
                    state[cname] = [{k: x for k, x in m.items() if x is not None} for m in c[i]]
            if other is not None and other[i]:
                state.update(json.loads(other[i]))
            b = cols["behaviour"][i]
            if b.__class__ is not str:
                raise TraceError(f"{trace.path}: row {row + i}: not a decision record: 'behaviour' "
                                 "must be a behaviour name")
            rec = {"t": t, "state": state, "request": cols["request"][i], "behaviour": b}
            if started is not None and started[i] is not None:
                rec["memory"] = {"clock.started": started[i]}
            yield rec
        row += table.num_rows


def replay_recording(env, s: Slice, explain: int = 0):
    """One trace's Partial (see replay.Partial), every record stepped in order."""
    from .replay import Partial
    spec = env.spec
    cids = list(env.constraint_ids)
    index = {c: j for j, c in enumerate(cids)}
    binding = np.zeros(len(cids), dtype=np.int64)
    undefined = np.zeros(len(cids), dtype=np.int64)
    mins: list = [None] * len(cids)
    changes, ignored, explained = [], set(), []
    ctl = env.controller()
    trace = open_trace(s.path)
    prev = None
    row = -1
    for row, rec in enumerate(ticks(trace)):
        if restarts(prev, rec):
            ctl.reset()
        prev = rec
        recorded = rec["state"]
        if dict in map(type, recorded.values()):
            try:
                recorded = flatten(recorded, leaves=spec.variables)
            except StateError as e:
                raise ReplayError(f"{s.path}: record at t = {rec['t']:g}: {e}") from None
        state = {k: v for k, v in recorded.items() if kept_key(spec, k)}
        if len(state) != len(recorded):
            ignored.update(k for k in recorded if k not in state)
        state.setdefault("t", rec["t"])
        request = rec.get("request")
        if request is not None and request not in spec.behaviours:
            raise ReplayError(f"{s.path}: the trace records requests for {request!r}, which envelope "
                              f"{env.id!r} does not have (behaviours: {', '.join(spec.behaviours)})")
        try:
            d = ctl.step(state, request)
        except StateError as e:
            raise ReplayError(f"{s.path}: record at t = {rec['t']:g}: {e}") from None
        t = float(rec["t"])
        for c in d.binding:
            binding[index[c]] += 1
        for j, m in enumerate(d.values):
            if not math.isfinite(m):
                undefined[j] += 1
            elif mins[j] is None or m < mins[j][0]:
                mins[j] = (float(m), row, t)
        if d.behaviour != rec["behaviour"]:
            changes.append({"trace": s.path, "t": t, "recorded": rec["behaviour"], "now": d.behaviour,
                            "binding": list(d.binding), "request": request, "tick": row})
            if len(explained) < explain:
                explained.append((row, ctl.tick_state(), request))
    part = Partial(s.trace, 0, row + 1, changes, binding, mins, undefined, ignored,
                   list(getattr(trace, "warnings", [])))
    part.explain = explained
    return part
