"""`ingest`: a ROS bag to a decision trace, by sample-and-hold at a fixed tick rate.

Tick k is at t = k / rate seconds after the bag's first message (on the recording clock).
At each tick every mapped variable holds the value of the latest message of its topic at or
before the tick; if there is none yet, or it is older than max_age, or it could not be read,
the reading is missing, so every constraint that reads it is violated (fail-safe) and the
trace records why under input_errors. Each tick is decided by the envelope's own runtime
(`Envelope.decide`, nominal candidate), exactly as the robot's controller would."""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..trace import TraceError, TraceWriter
from .bag import Recording, read_bag
from .mapping import Mapping


@dataclass
class IngestResult:
    ticks: int
    topics: dict[str, int]
    stale: dict[str, int]
    trace: str
    decisions: Counter = field(default_factory=Counter)
    unmapped: list[str] = field(default_factory=list)
    unreadable: dict[str, int] = field(default_factory=dict)
    duration: float = 0.0
    messages: int = 0

    def to_json(self) -> dict:
        return {"ticks": self.ticks, "topics": self.topics, "stale": self.stale,
                "trace": self.trace, "messages": self.messages, "duration": self.duration,
                "decisions": dict(self.decisions), "unmapped": self.unmapped,
                "unreadable": self.unreadable}


@dataclass
class _Held:
    """One mapped variable's reading at every tick, with what made it missing."""
    var: str
    topic: str
    values: list                         # Python values, None where missing
    have: np.ndarray                     # a message at or before the tick
    age: np.ndarray                      # seconds since that message
    fresh: np.ndarray
    unreadable: np.ndarray               # that message could not be read
    max_age: float

    def why_missing(self, i: int) -> str:
        if not self.have[i]:
            return f"missing: no {self.topic} message yet"
        if not self.fresh[i]:
            return (f"missing: stale, the last {self.topic} message is {self.age[i]:.3g} s old "
                    f"(max_age {self.max_age:g} s)")
        if self.unreadable[i]:
            return f"missing: the last {self.topic} message could not be read"
        return f"missing: the last {self.topic} message has no such element"


def tick_times(rec: Recording, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """(t in seconds, recording time in ns) of every tick from the first message to the last."""
    n = int((rec.end - rec.start) / 1e9 * rate + 1e-9) + 1
    k = np.arange(n)
    ns = rec.start + np.rint(k * (1e9 / rate)).astype(np.int64)
    t = np.round(k / rate, 9)
    return t, ns


def hold(rec: Recording, mapping: Mapping, ticks_ns: np.ndarray) -> list[_Held]:
    """Sample-and-hold every mapped variable at the ticks."""
    out = []
    max_age_ns = round(mapping.max_age * 1e9)
    for topic, series in rec.series.items():
        idx = np.searchsorted(series.times, ticks_ns, side="right") - 1
        have = idx >= 0
        safe = np.maximum(idx, 0)
        age_ns = ticks_ns - (series.times[safe] if len(series.times) else ticks_ns)
        fresh = have & (age_ns <= max_age_ns)
        empty = len(series.times) == 0
        unreadable = np.zeros(len(ticks_ns), bool) if empty else series.bad[safe] & have
        for src, col in zip(series.sources, series.values):
            vals = np.full(len(ticks_ns), None, dtype=object) if empty else col[safe]
            vals[~fresh] = None
            out.append(_Held(src.var, topic, vals.tolist(), have, age_ns / 1e9, fresh,
                             unreadable, mapping.max_age))
    return out


def ingest(env, bag: str | Path, mapping: Mapping, trace: str | Path) -> IngestResult:
    """Read `bag`, decide every tick under `env`, write the trace to `trace` (a new file)."""
    trace = Path(trace)
    if trace.exists():
        raise TraceError(f"{trace}: exists already; ingest writes a new trace (remove it or "
                         "choose another name)")
    rec = read_bag(bag, mapping, env.spec)
    t, ns = tick_times(rec, mapping.rate)
    held = hold(rec, mapping, ns)
    stale = {h.var: int((~h.fresh).sum()) for h in held}
    unmapped = [v for v in env.spec.variables if v not in mapping.sources and v not in mapping.constants]
    res = IngestResult(len(t), {k: len(s.times) for k, s in rec.series.items()}, stale, str(trace),
                       unmapped=unmapped, duration=(rec.end - rec.start) / 1e9, messages=rec.messages,
                       unreadable={k: s.unreadable for k, s in rec.series.items() if s.unreadable})
    by_var = {h.var: h for h in held}
    cols = [(h.var, h.values) for h in held]
    consts = dict(mapping.constants)
    counts = res.decisions
    decide = env.decide
    with TraceWriter(trace, env) as w:
        for i, ti in enumerate(t.tolist()):
            state = dict(consts)
            for v, col in cols:
                x = col[i]
                if x is not None:
                    state[v] = x
            d = decide(state)
            if d.input_errors:
                for e in d.input_errors:
                    h = by_var.get(e.get("variable"))
                    if h is not None and e["problem"] == "missing":
                        e["problem"] = h.why_missing(i)
            w.append(d, ti)
            counts[d.behaviour] += 1
    return res
