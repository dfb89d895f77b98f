"""Reading the mapped topics of a ROS bag (rosbags: ROS 2 MCAP / sqlite3, ROS 1) as one
stream of (topic slot, recording time, field values), in time order."""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

from .errors import BagError, MappingError, need
from .mapping import Mapping, Source

KINDS = {"real": "a number", "int": "a number", "bool": "a bool", "enum": "a string"}
UNREADABLE = (ValueError, IndexError, TypeError, OverflowError, struct.error)


@dataclass
class Topic:
    """A mapped topic: its sources (in the order its reader returns their values)."""
    name: str
    msgtype: str
    sources: list[Source]
    read: object                     # raw bytes -> tuple of values
    connections: list
    messages: int = 0
    unreadable: int = 0              # could not be read, or declared by the bag and lost


@dataclass
class Bag:
    """An open bag, ready to stream its mapped topics."""
    path: Path
    start: int                       # ns of the bag's first message (t = 0)
    end: int                         # ns of its last message
    topics: list[Topic] = field(default_factory=list)
    reader: object = None

    def stream(self):
        """(slot, time ns, values or None when unreadable), in time order."""
        slot_of = {c.id: i for i, t in enumerate(self.topics) for c in t.connections}
        conns = [c for t in self.topics for c in t.connections]
        if not conns:
            return
        every = len(conns) == len(self.reader.connections)
        [one] = self.reader.readers               # one path: read it directly, no merge
        reads = [t.read for t in self.topics]
        seen = [0] * len(self.topics)
        bad = [0] * len(self.topics)
        previous = self.start
        try:
            for conn, stamp, raw in one.messages(connections=() if every else conns):
                i = slot_of[conn.id]
                if stamp < previous:
                    raise BagError(f"{self.path}: messages are not in time order "
                                   f"({conn.topic} at {stamp} ns after {previous} ns)")
                previous = stamp
                seen[i] += 1
                try:
                    values = reads[i](raw)
                except UNREADABLE:
                    bad[i] += 1
                    values = None
                yield i, stamp, values
        except (MappingError, BagError):
            raise
        except Exception as e:                   # rosbags' own errors mid-file: unreadable bag
            raise BagError(f"{self.path}: cannot read the bag: {_say(e)}") from None
        else:                                    # messages the bag declares but did not give
            for i, t in enumerate(self.topics):
                declared = sum(getattr(c, "msgcount", 0) or 0 for c in t.connections)
                if declared > seen[i]:
                    bad[i] += declared - seen[i]
        finally:
            for t, n, u in zip(self.topics, seen, bad):
                t.messages += n
                t.unreadable += u

    def close(self) -> None:
        if self.reader is not None:
            self.reader.close()
            self.reader = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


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


def open_bag(path: str | Path, mapping: Mapping, spec) -> Bag:
    """Open `path` and compile a reader for each topic `mapping` names; MappingError (naming
    its line) for a topic, field or type the bag does not have, BagError for a bag that
    cannot be read."""
    need("rosbags", "ros", "reading ROS bags")
    from rosbags.highlevel import AnyReader
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    from .mcap_trace import PROFILE, mcap_profile
    if mcap_profile(path) == PROFILE:
        raise BagError(f"{path}: a certexplain MCAP trace, not a ROS bag (ask, replay and view read it)")
    standard = _StandardTypes(path.suffix == ".bag")
    try:
        reader = AnyReader([path], default_typestore=standard)
        reader.open()
    except Exception as e:                      # rosbags raises several kinds; all mean unreadable
        raise BagError(f"{path}: cannot read the bag: {_say(e)}") from None
    try:
        if reader.message_count == 0:
            raise BagError(f"{path}: the bag has no messages")
        bag = Bag(path, reader.start_time, reader.end_time - 1, reader=reader)
        for topic, sources in mapping.topics().items():
            bag.topics.append(_topic(reader, standard, path, topic, sources, spec))
        return bag
    except (MappingError, BagError):
        reader.close()
        raise
    except Exception as e:
        reader.close()
        raise BagError(f"{path}: cannot read the bag: {_say(e)}") from None


def _topic(reader, standard, path: Path, topic: str, sources: list[Source], spec) -> Topic:
    from .fields import FieldError, compile_reader, leaf_type
    where = sources[0].where
    info = reader.topics.get(topic)
    if info is None:
        raise MappingError(f"{where}: topic {topic!r} is not in {path} "
                           f"(topics: {', '.join(sorted(reader.topics)) or 'none'})")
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
    read = compile_reader(ts, info.msgtype, [s.field for s in sources], ros1=not reader.is2)
    return Topic(topic, info.msgtype, list(sources), read, list(info.connections))


def _say(e: Exception) -> str:
    text = " ".join(str(a) for a in e.args) if e.args else type(e).__name__
    return text or type(e).__name__
