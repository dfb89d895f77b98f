"""Reading the mapped topics of a ROS bag (rosbags: ROS 2 MCAP / sqlite3, ROS 1) into
per-topic series of (recording time, field values)."""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import BagError, MappingError, need
from .mapping import Mapping

KINDS = {"real": "a number", "int": "a number", "bool": "a bool", "enum": "a string"}


@dataclass
class Series:
    """One topic's messages: recording times (ns) and, per mapped source, the values
    (None where a message could not be read or lacks the element)."""
    topic: str
    msgtype: str
    sources: list                      # mapping.Source, in column order
    times: np.ndarray
    values: list[np.ndarray]           # object arrays, one per source
    bad: np.ndarray                    # messages that could not be read
    unreadable: int = 0


@dataclass
class Recording:
    path: Path
    start: int                         # ns of the bag's first message (t = 0)
    end: int                           # ns of its last message
    series: dict[str, Series] = field(default_factory=dict)
    messages: int = 0                  # messages read (mapped topics)


def _fits(kind: str, base: str) -> bool:
    from .fields import NUMERIC
    if kind in ("real", "int"):
        return base in NUMERIC
    if kind == "bool":
        return base == "bool"
    return base == "string"


class _StandardTypes:
    """rosbags' store of the standard ROS message types, built only if a bag lacks definitions
    (AnyReader reads only `fielddefs` of its default store)."""

    def __init__(self, ros1: bool):
        self.ros1 = ros1
        self._store = None

    @property
    def store(self):
        if self._store is None:
            from rosbags.typesys import Stores, get_typestore
            self._store = get_typestore(Stores.ROS1_NOETIC if self.ros1 else Stores.LATEST)
        return self._store

    @property
    def fielddefs(self):
        return self.store.fielddefs


def read_bag(path: str | Path, mapping: Mapping, spec) -> Recording:
    """Read the topics `mapping` names; MappingError (naming its line) for a topic, field or
    type the bag does not have, BagError for a bag that cannot be read."""
    need("rosbags", "ros", "reading ROS bags")
    from rosbags.highlevel import AnyReader
    from .fields import FieldError, compile_reader, leaf_type
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    try:
        standard = _StandardTypes(path.suffix == ".bag")
        reader = AnyReader([path], default_typestore=standard)
        reader.open()
    except Exception as e:                      # rosbags raises several kinds; all mean unreadable
        raise BagError(f"{path}: cannot read the bag: {_say(e)}") from None
    try:
        ros1 = not reader.is2
        topics = reader.topics
        if reader.message_count == 0:
            raise BagError(f"{path}: the bag has no messages")
        plan = []
        for topic, sources in mapping.topics().items():
            where = sources[0].where
            info = topics.get(topic)
            if info is None:
                raise MappingError(f"{where}: topic {topic!r} is not in {path} "
                                   f"(topics: {', '.join(sorted(topics)) or 'none'})")
            if info.msgtype is None:
                raise MappingError(f"{where}: topic {topic!r} carries more than one message type in {path}")
            ts = reader.typestore
            if info.msgtype not in ts.fielddefs:
                ts = standard.store
                if info.msgtype not in ts.fielddefs:
                    raise MappingError(f"{where}: topic {topic!r} has type {info.msgtype!r}, which "
                                       "the bag does not define and is not a standard ROS type")
            for s in sources:
                try:
                    base = leaf_type(ts, info.msgtype, s.field)
                except FieldError as e:
                    raise MappingError(f"{s.where}: {s.var!r}: field {s.field!r} of {topic} "
                                       f"({info.msgtype}): {e}") from None
                kind = spec.variables[s.var].type.kind
                if not _fits(kind, base):
                    raise MappingError(f"{s.where}: {s.var!r} is {kind} and needs {KINDS[kind]}, but "
                                       f"{topic} {s.field} is {base}")
            fn = compile_reader(ts, info.msgtype, [s.field for s in sources], ros1=ros1)
            plan.append((topic, info, sources, fn))
        rec = Recording(path, reader.start_time, reader.end_time - 1)
        rec.messages = _collect(reader, plan, rec)
        return rec
    except (MappingError, BagError):
        raise
    except Exception as e:
        raise BagError(f"{path}: cannot read the bag: {_say(e)}") from None
    finally:
        reader.close()


def _collect(reader, plan, rec: Recording) -> int:
    slot_of, times, rows, fns, bad = {}, [], [], [], []
    for i, (topic, info, sources, fn) in enumerate(plan):
        for c in info.connections:
            slot_of[c.id] = i                    # ids are unique within the one bag read
        times.append([])
        rows.append([])
        fns.append(fn)
        bad.append(0)
    conns = [c for _, info, _, _ in plan for c in info.connections]
    n = 0
    if conns:
        every = len(conns) == len(reader.connections)
        [bag] = reader.readers                  # one path: read it directly, no merge of readers
        for conn, stamp, raw in bag.messages(connections=() if every else conns):
            i = slot_of[conn.id]
            times[i].append(stamp)
            try:
                rows[i].append(fns[i](raw))
            except (ValueError, IndexError, TypeError, OverflowError, struct.error):
                rows[i].append(None)
                bad[i] += 1
            n += 1
    for i, (topic, info, sources, _) in enumerate(plan):
        t = np.asarray(times[i], dtype=np.int64)
        order = np.argsort(t, kind="stable")
        cols = []
        for j in range(len(sources)):
            col = np.empty(len(rows[i]), dtype=object)
            col[:] = [r[j] if r is not None else None for r in rows[i]]
            cols.append(col[order])
        badrows = np.array([r is None for r in rows[i]], dtype=bool)[order]
        rec.series[topic] = Series(topic, info.msgtype, sources, t[order], cols, badrows, bad[i])
    return n


def _say(e: Exception) -> str:
    text = " ".join(str(a) for a in e.args) if e.args else type(e).__name__
    return text or type(e).__name__
