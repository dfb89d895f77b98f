"""`ingest`: a ROS bag to a decision trace, by sample-and-hold at a fixed tick rate.

Tick k is at t = k / rate seconds after the bag's first message (on the recording clock),
up to the last message. At each tick every mapped variable holds the value in the latest
message of its topic at or before the tick; if there is none yet, or it is older than
max_age (the variable's own, else the mapping's), or it could not be read, or it lacks the
indexed element, the reading is missing, so every constraint that reads it is violated
(fail-safe) and the trace records why under input_errors. Each tick is decided by the
envelope's own runtime (nominal candidate), exactly as the robot's controller would: for
an envelope with memory one controller steps through the ticks (each state carries its
`t`), so `held_for`, `within`, `rate` and `previous_decision` see the bag's history. The bag is streamed in time order: memory does not grow with its length."""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..trace import TraceError, TraceWriter
from .bag import open_bag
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


MAX_TICKS = 10_000_000          # ticks one ingest writes (about 11.5 days at 10 Hz)
MAX_GAP = 3600.0                # seconds without any mapped message that ingest fills


def tick_count(start: int, end: int, rate: float) -> int:
    """How many ticks from the first message (tick 0) to the last."""
    return int((end - start) / 1e9 * rate + 1e-9) + 1


def check_span(bag, start: int, end: int, rate: float) -> int:
    """The tick count, or IngestError beyond MAX_TICKS (before anything is written)."""
    span = (end - start) / 1e9
    if span * rate >= MAX_TICKS:
        raise IngestError(f"{bag}: {span:.6g} s of messages at {rate:g} Hz would be "
                          f"{span * rate:.3g} ticks, more than ingest writes ({MAX_TICKS:,}); "
                          "ingest a shorter part of the bag, or a lower rate")
    return tick_count(start, end, rate)


def check_rate(env, mapping: Mapping) -> None:
    """For an envelope with memory, ticks 1/rate apart must lie within its `[time] dt`
    (else every tick after the first has an unusable time: a mapping mistake, not data)."""
    dt = getattr(env.spec, "dt", None)
    if getattr(env, "temporal", None) is None or not dt:
        return
    step = 1.0 / mapping.rate
    if not dt[0] * (1 - 1e-6) <= step <= dt[1] * (1 + 1e-6):
        raise IngestError(f"{mapping.path}: rate = {mapping.rate:g} puts ticks {step:g} s apart, outside "
                          f"envelope {env.id!r}'s [time] dt = [{dt[0]:g}, {dt[1]:g}]: choose a rate "
                          f"between {1 / dt[1]:g} and {1 / dt[0]:g} ticks per second")


class IngestError(TraceError):
    """A bag ingest refuses (beyond its limits); nothing is written."""


def tick_time(start: int, k: int, rate: float) -> tuple[float, int]:
    """(t in seconds, recording time in ns) of tick k."""
    return round(k / rate, 9), start + round(k * (1e9 / rate))


def why_missing(topic: str, held, tick_ns: int, max_age: float) -> str | None:
    """Why a held message gives no reading at this tick (None: it is fresh and readable)."""
    if held is None:
        return f"missing: no {topic} message yet"
    stamp, values = held
    if tick_ns - stamp > round(max_age * 1e9):
        return (f"missing: stale, the last {topic} message is {(tick_ns - stamp) / 1e9:.3g} s old "
                f"(max_age {max_age:g} s)")
    if values is None:
        return f"missing: the last {topic} message could not be read"
    return None


def ingest(env, bag: str | Path, mapping: Mapping, trace: str | Path) -> IngestResult:
    """Read `bag`, decide every tick under `env`, write the trace to `trace` (a new file)."""
    trace = Path(trace)

    def exists() -> None:
        if trace.exists() or trace.is_symlink():
            raise TraceError(f"{trace}: exists already; ingest writes a new trace (remove it or "
                             "choose another name)")
    exists()
    rate = mapping.rate
    check_rate(env, mapping)
    gap = round(MAX_GAP * 1e9)
    with open_bag(bag, mapping, env.spec) as b:
        n = check_span(bag, b.start, b.end, rate)
        slots = [(i, j, s.var, t.name, s.max_age, round(s.max_age * 1e9))
                 for i, t in enumerate(b.topics) for j, s in enumerate(t.sources)]
        stale = {slot[2]: 0 for slot in slots}
        latest: list = [None] * len(b.topics)
        counts: Counter = Counter()
        consts = dict(mapping.constants)
        timed = getattr(env, "temporal", None) is not None
        decide = env.controller().step if timed else env.decide
        k = 0
        t, tick_ns = tick_time(b.start, 0, rate)
        previous = b.start
        with TraceWriter(trace, env, replace=True) as w:
            exists()                                # another ingest finished meanwhile

            def emit() -> None:
                state = dict(consts)
                reasons = None
                for i, j, var, topic, max_age, max_age_ns in slots:
                    held = latest[i]
                    if held is not None and held[1] is not None and tick_ns - held[0] <= max_age_ns:
                        x = held[1][j]
                        if x is not None:
                            state[var] = x
                            continue
                        why = "missing: the last {} message has no such element".format(topic)
                    else:
                        why = why_missing(topic, held, tick_ns, max_age)
                        if held is None or tick_ns - held[0] > max_age_ns:
                            stale[var] += 1
                    reasons = reasons or {}
                    reasons[var] = why
                if timed:
                    state["t"] = t
                d = decide(state)
                if reasons:
                    for e in d.input_errors:
                        why = reasons.get(e.get("variable"))
                        if why is not None and e["problem"] == "missing":
                            e["problem"] = why
                w.append(d, t)
                counts[d.behaviour] += 1

            for slot, stamp, values in b.stream():
                if stamp - previous > gap:
                    raise IngestError(f"{bag}: no message for {(stamp - previous) / 1e9:.6g} s before "
                                      f"t = {(stamp - b.start) / 1e9:.6g} s, more than the longest gap "
                                      f"ingest fills ({MAX_GAP:g} s): a stray message, or two "
                                      "recordings in one bag; ingest them apart")
                previous = stamp
                while stamp > tick_ns and k < n:   # every message up to the tick is in
                    emit()
                    k += 1
                    t, tick_ns = tick_time(b.start, k, rate)
                latest[slot] = (stamp, values)
            while k < n:
                emit()
                k += 1
                t, tick_ns = tick_time(b.start, k, rate)
        unmapped = [v for v in env.spec.variables if v not in mapping.sources and v not in mapping.constants]
        return IngestResult(n, {tp.name: tp.messages for tp in b.topics}, stale, str(trace), counts,
                            unmapped, {tp.name: tp.unreadable for tp in b.topics if tp.unreadable},
                            (b.end - b.start) / 1e9, sum(tp.messages for tp in b.topics))
