"""MCAP decision traces: the JSON Lines records in an MCAP file that Foxglove opens as it is.

Profile `certexplain` (a ROS 2 bag, also `.mcap`, says `ros2`); JSON message encoding;
everything in frame `site`. Channels:

- `/certexplain/tick`: each tick's whole trace record, exactly as a JSON Lines line holds it
  (non-finite margins as "Infinity" / "-Infinity"); readers read only this channel;
- `/certexplain/decision`: t, behaviour, binding, margins and each constraint's status;
- `/certexplain/scene` (`foxglove.SceneUpdate`): the map of view/scene.py (robot, points,
  members, occluder, zones), for an envelope whose spec gives positions;
- `/certexplain/explanation` (`foxglove.Log`): at each decision change, the `why` text.

Log times are the record's t in nanoseconds (t must be >= 0). The trace header (format,
envelope id, version, digest) is the metadata record `certexplain`. The writer writes a
temporary file beside the target, holding `<trace>.lock`, and renames it over the target on
`close` (a reader never sees half a file). The reader checks CRCs, the header and every
record as the JSON Lines reader does; any damage is a TraceError naming the file."""
from __future__ import annotations

import json
import math
import struct
from bisect import bisect_right
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..decision import Decision
from ..errors import CertexplainError, StateError
from ..outfile import OutputError, Replacement, WriterLock, check_target
from ..trace import FORMAT, FORMATS, Trace, TraceError, header, record, record_problem, served
from ..state import json_value

PROFILE = "certexplain"
FRAME = "site"
META = "certexplain"
TICK, DECISION, SCENE, EXPLANATION = ("/certexplain/tick", "/certexplain/decision",
                                      "/certexplain/scene", "/certexplain/explanation")
MAGIC = b"\x89MCAP0\r\n"
INFO = 2                                  # foxglove.LogLevel INFO

_TIME = {"type": "object", "title": "time",
         "properties": {"sec": {"type": "integer", "minimum": 0},
                        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
_DURATION = {"type": "object", "title": "duration",
             "properties": {"sec": {"type": "integer"},
                            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
_VEC = {"title": "foxglove.Vector3", "type": "object",
        "properties": {k: {"type": "number"} for k in "xyz"}}
_POINT = {"title": "foxglove.Point3", "type": "object",
          "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"title": "foxglove.Quaternion", "type": "object",
         "properties": {k: {"type": "number"} for k in "xyzw"}}
_POSE = {"title": "foxglove.Pose", "type": "object", "properties": {"position": _VEC, "orientation": _QUAT}}
_COLOR = {"title": "foxglove.Color", "type": "object",
          "properties": {k: {"type": "number", "minimum": 0, "maximum": 1} for k in "rgba"}}
_MARGIN = {"oneOf": [{"type": "number"}, {"enum": ["Infinity", "-Infinity"]}, {"type": "null"}]}


def _array(item: dict) -> dict:
    return {"type": "array", "items": item}


SCHEMAS = {
    TICK: {"title": "certexplain.TraceRecord",
           "description": "One tick of a certexplain decision trace, as a JSON Lines trace line holds it",
           "type": "object", "required": ["t", "state", "request", "candidate", "behaviour", "active",
                                           "binding", "margins"],
           "properties": {"t": {"type": "number"}, "state": {"type": "object"},
                          "request": {"type": ["string", "null"]}, "candidate": {"type": "string"},
                          "behaviour": {"type": "string"}, "active": _array({"type": "string"}),
                          "binding": _array({"type": "string"}),
                          "margins": {"type": "object", "additionalProperties": _MARGIN},
                          "input_errors": _array({"type": "object"}), "memory": {"type": "object"}}},
    DECISION: {"title": "certexplain.Decision",
               "description": "A tick's decision: behaviour, binding constraints, margins and statuses",
               "type": "object", "required": ["t", "behaviour", "binding", "margins", "statuses"],
               "properties": {"t": {"type": "number"}, "behaviour": {"type": "string"},
                              "binding": _array({"type": "string"}),
                              "margins": {"type": "object", "additionalProperties": _MARGIN},
                              "statuses": {"type": "object", "additionalProperties":
                                           {"enum": ["holds", "violated", "uncertain"]}}}},
    SCENE: {"title": "foxglove.SceneUpdate", "type": "object", "properties": {
        "deletions": _array({"title": "foxglove.SceneEntityDeletion", "type": "object", "properties": {
            "timestamp": _TIME, "type": {"title": "foxglove.SceneEntityDeletionType",
                                         "oneOf": [{"title": "MATCHING_ID", "const": 0}, {"title": "ALL", "const": 1}]},
            "id": {"type": "string"}}}),
        "entities": _array({"title": "foxglove.SceneEntity", "type": "object", "properties": {
            "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
            "lifetime": _DURATION, "frame_locked": {"type": "boolean"},
            "metadata": _array({"title": "foxglove.KeyValuePair", "type": "object",
                                "properties": {"key": {"type": "string"}, "value": {"type": "string"}}}),
            "spheres": _array({"title": "foxglove.SpherePrimitive", "type": "object",
                               "properties": {"pose": _POSE, "size": _VEC, "color": _COLOR}}),
            "lines": _array({"title": "foxglove.LinePrimitive", "type": "object", "properties": {
                "type": {"title": "foxglove.LineType", "oneOf": [{"title": "LINE_STRIP", "const": 0},
                                                                 {"title": "LINE_LOOP", "const": 1},
                                                                 {"title": "LINE_LIST", "const": 2}]},
                "pose": _POSE, "thickness": {"type": "number", "minimum": 0},
                "scale_invariant": {"type": "boolean"}, "points": _array(_POINT), "color": _COLOR,
                "colors": _array(_COLOR), "indices": _array({"type": "integer", "minimum": 0})}}),
            "texts": _array({"title": "foxglove.TextPrimitive", "type": "object", "properties": {
                "pose": _POSE, "billboard": {"type": "boolean"}, "font_size": {"type": "number", "minimum": 0},
                "scale_invariant": {"type": "boolean"}, "color": _COLOR, "text": {"type": "string"}}}),
        }})}},
    EXPLANATION: {"title": "foxglove.Log", "type": "object", "properties": {
        "timestamp": _TIME,
        "level": {"title": "foxglove.LogLevel", "oneOf": [
            {"title": n, "const": i} for i, n in enumerate(["UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"])]},
        "message": {"type": "string"}, "name": {"type": "string"}, "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0}}},
}


def _mcap():
    try:
        import mcap.reader  # noqa: F401
        import mcap.writer  # noqa: F401
    except ImportError:
        raise TraceError("MCAP traces need mcap: pip install 'certexplain[fleet]'") from None


def mcap_profile(path: str | Path) -> str | None:
    """The profile of an MCAP file's header record (None: not an MCAP file), read without the
    mcap package: a certexplain trace says `certexplain`, a ROS 2 bag `ros2`."""
    try:
        with open(path, "rb") as f:
            head = f.read(8 + 9 + 4 + 256)
    except OSError:
        return None
    if not head.startswith(MAGIC) or len(head) < 21 or head[8] != 0x01:
        return None
    (n,) = struct.unpack_from("<I", head, 17)
    raw = head[21:21 + n]
    if len(raw) != n:
        return None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return None


def _stamp(t: float) -> dict:
    ns = round(t * 1e9)
    return {"sec": ns // 10**9, "nsec": ns % 10**9}


def _rgba(colour: str, a: float = 1.0) -> dict:
    h = colour.lstrip("#")
    return {"r": int(h[0:2], 16) / 255, "g": int(h[2:4], 16) / 255, "b": int(h[4:6], 16) / 255, "a": a}


def _pose(x: float, y: float, z: float = 0.0) -> dict:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}


def scene_update(sc, t: float) -> dict:
    """A view/scene.py Scene as a foxglove.SceneUpdate: one SceneEntity per drawn thing (id:
    the scene's entity name); points as spheres, zones as line loops, each with its label."""
    stamp = _stamp(t)
    ents = []
    for e in sc.entities:
        ent = {"timestamp": stamp, "frame_id": FRAME, "id": e.entity, "lifetime": {"sec": 0, "nsec": 0},
               "frame_locked": False, "metadata": [{"key": "kind", "value": e.kind}],
               "texts": [{"pose": _pose(e.x, e.y, 0.6), "billboard": True, "font_size": 12.0,
                          "scale_invariant": True, "color": _rgba(e.colour), "text": e.label}]}
        if e.kind == "zone":
            a0 = math.radians(e.start) if e.start is not None else 0.0
            a1 = math.radians(e.end) if e.end is not None else 2 * math.pi
            steps = 48
            pts = [{"x": e.x + e.radius * math.cos(a0 + (a1 - a0) * k / steps),
                    "y": e.y + e.radius * math.sin(a0 + (a1 - a0) * k / steps), "z": 0.0}
                   for k in range(steps + (0 if e.start is None else 1))]
            if e.start is not None:
                pts.insert(0, {"x": e.x, "y": e.y, "z": 0.0})
            ent["lines"] = [{"type": 1, "pose": _pose(0.0, 0.0), "thickness": 2.0, "scale_invariant": True,
                             "points": pts, "color": _rgba(e.colour), "colors": [], "indices": []}]
        else:
            size = 0.6 if e.kind == "robot" else 0.4
            ent["spheres"] = [{"pose": _pose(e.x, e.y, size / 2),
                               "size": {"x": size, "y": size, "z": size},
                               "color": _rgba(e.colour, 0.5 if e.kind in ("counterfactual", "what-if") else 1.0)}]
        ents.append(ent)
    return {"deletions": [{"timestamp": stamp, "type": 1, "id": ""}], "entities": ents}


def decision_message(rec: dict, d: Decision) -> dict:
    return {"t": rec["t"], "behaviour": rec["behaviour"], "binding": rec["binding"],
            "margins": rec["margins"], "statuses": d.status}


class MCAPTraceWriter:
    """Writes decisions to an MCAP trace; same use as trace.TraceWriter (append, close).

    It holds `<path>.lock` and writes a temporary file beside the target, renamed over it by
    `close`; an error, an exception or a signal in the `with` block discards it. An existing
    trace recorded under the same envelope is kept and appended to, unless `replace`."""

    def __init__(self, path: str | Path, envelope, *, replace: bool = False, explain: bool = True):
        _mcap()
        from mcap.writer import CompressionType, Writer
        self.path = Path(path)
        self.envelope = envelope
        self.explain = explain
        self._w = self._new = self._lock = None
        self._last_t, self._last_b = -math.inf, None
        self._encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
        try:
            from ..view.scene import layout_of
            self._layout = layout_of(envelope)
        except CertexplainError:
            self._layout = None
        try:
            target = check_target(self.path, what="trace", force=True)
            self._lock = WriterLock(target, "trace")
            Replacement.sweep(target)
            existing = None
            if not replace and target.exists() and target.stat().st_size > 0:
                existing = open_mcap_trace(target)
                if existing.header.get("format") != FORMAT:
                    raise TraceError(f"{self.path}: a {existing.header.get('format')} trace; this writer "
                                     f"writes {FORMAT} records: write a new trace")
                if existing.header.get("digest") != envelope.digest:
                    raise TraceError(f"{self.path}: recorded under envelope digest "
                                     f"{str(existing.header.get('digest', '?'))[:12]}, not "
                                     f"{envelope.digest[:12]}; write a new trace")
            self._new = Replacement(target, what="trace", binary=True, suffix=".mcap")
            self._w = Writer(self._new.file, compression=CompressionType.ZSTD, enable_data_crcs=True)
            self._w.start(profile=PROFILE, library="certexplain")
            self._w.add_metadata(META, {k: str(v) for k, v in header(envelope).items()})
            self._channels = {}
            for topic, sch in SCHEMAS.items():
                if topic == SCENE and self._layout is None:
                    continue
                sid = self._w.register_schema(sch["title"], "jsonschema", json.dumps(sch).encode())
                self._channels[topic] = self._w.register_channel(topic, "json", sid, {"frame_id": FRAME})
            self._seq = 0
            if existing is not None:
                self._copy(existing)
        except OutputError as e:
            self.discard()
            raise TraceError(str(e)) from None
        except OSError as e:
            self.discard()
            raise TraceError(f"{self.path}: cannot write the trace: {e.strerror or e}") from None
        except BaseException:
            self.discard()
            raise

    def _copy(self, existing: "MCAPTrace") -> None:
        """The existing trace's messages, channel by channel as they were written."""
        from mcap.records import Channel, Message
        from mcap.stream_reader import StreamReader
        topics = {}
        with reading(existing.path), open(existing.path, "rb") as f:
            for r in StreamReader(f, validate_crcs=True).records:
                if isinstance(r, Channel):
                    topics[r.id] = r.topic
                elif isinstance(r, Message) and topics.get(r.channel_id) in self._channels:
                    self._put(topics[r.channel_id], r.log_time, r.data)
        last = existing.records_list[-1] if existing.records_list else None
        if last is not None:
            self._last_t, self._last_b = last["t"], last["behaviour"]

    def _put(self, topic: str, ns: int, data: bytes) -> None:
        self._w.add_message(self._channels[topic], log_time=ns, data=data, publish_time=ns, sequence=self._seq)
        self._seq += 1

    def append(self, decision: Decision, t: float) -> None:
        """Write one tick: its record, decision, scene and (at a change) explanation."""
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise TraceError(f"{self.path}: record time t = {t!r} is not a number") from None
        if not (t >= self._last_t and math.isfinite(t) and t >= 0):
            raise TraceError(f"{self.path}: record time t = {t!r} is not a finite number >= 0 at or "
                             f"after the last record's t = {self._last_t:g}: records are in time order "
                             "(an MCAP trace's log times start at 0)")
        self._last_t = t
        rec = record(decision, t)
        ns = round(t * 1e9)
        try:
            self._put(TICK, ns, self._encode(rec).encode())
            self._put(DECISION, ns, self._encode(decision_message(rec, decision)).encode())
            if SCENE in self._channels:
                self._put(SCENE, ns, self._encode(self._scene(rec)).encode())
            if decision.behaviour != self._last_b:
                self._put(EXPLANATION, ns, self._encode(self._why(rec, decision)).encode())
        except OSError as e:
            raise TraceError(f"{self.path}: cannot write the trace: {e.strerror or e}") from None
        self._last_b = decision.behaviour

    def _scene(self, rec: dict) -> dict:
        from ..view.scene import scene
        try:
            sc = scene(self.envelope, served(rec), layout=self._layout)
        except (CertexplainError, ValueError, TypeError):     # no usable robot position this tick
            return {"deletions": [{"timestamp": _stamp(rec["t"]), "type": 1, "id": ""}], "entities": []}
        out = scene_update(sc, rec["t"])
        if not _finite(out):                                  # a position JSON cannot hold
            return {"deletions": out["deletions"], "entities": []}
        return out

    def _why(self, rec: dict, d: Decision) -> dict:
        """The explanation of a decision change (the why text, without the sufficient reason:
        `certexplain why --trace` gives that)."""
        try:
            text = self.envelope.why(served(rec)["state"], d.request, sufficient=False).text
        except (CertexplainError, ValueError, TypeError) as e:
            text = f"{d.behaviour} (no explanation: {e})"
        return {"timestamp": _stamp(rec["t"]), "level": INFO, "message": text,
                "name": f"certexplain {self.envelope.id}", "file": "", "line": 0}

    def fsync(self) -> None:
        """An MCAP trace is complete once closed (it has no durable partial state)."""

    def close(self) -> None:
        if self._w is None:
            return
        try:
            self._w.finish()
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


def _finite(obj) -> bool:
    if obj.__class__ is float:
        return math.isfinite(obj)
    if obj.__class__ is dict:
        return all(map(_finite, obj.values()))
    if obj.__class__ is list:
        return all(map(_finite, obj))
    return True


@contextmanager
def reading(path):
    """The mcap package's errors on a damaged file (bit flips, truncation) as a TraceError
    naming the file."""
    try:
        yield
    except CertexplainError:
        raise
    except Exception as e:                   # mcap, zstd and struct raise many kinds: all mean damage
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise TraceError(f"{path}: a corrupt MCAP trace (cannot read it: {first[:200]})") from None


def _scan(path: Path) -> tuple[dict, list[dict]]:
    """One pass over the file, every record read in file order (never by the summary's
    offsets), the chunk and data-section CRCs checked: the trace header and the records of
    the tick channel, shape-checked, in time order. TraceError for anything else."""
    from mcap.records import Channel, DataEnd, Message, Metadata
    from mcap.stream_reader import StreamReader
    profile = mcap_profile(path)
    if profile is None:
        raise TraceError(f"{path}: not a certexplain trace (not an MCAP file)")
    if profile != PROFILE:
        hint = ": a ROS 2 bag; `certexplain ingest` reads it" if profile == "ros2" else ""
        raise TraceError(f"{path}: an MCAP file but not a certexplain trace (profile {profile!r}{hint})")
    metas, ticks, out, prev, ended = [], set(), [], -math.inf, False
    with reading(path), open(path, "rb") as f:
        for r in StreamReader(f, validate_crcs=True).records:
            if isinstance(r, Channel) and r.topic == TICK:
                if r.message_encoding != "json":
                    raise TraceError(f"{path}: {TICK} has encoding {r.message_encoding!r}, not json")
                ticks.add(r.id)
            elif isinstance(r, Metadata) and r.name == META:
                metas.append(dict(r.metadata))
            elif isinstance(r, DataEnd):
                ended = True
            elif isinstance(r, Message) and r.channel_id in ticks:
                rec = _tick(path, len(out), r)
                if rec["t"] < prev:
                    raise TraceError(f"{path}: {TICK} message {len(out)}: record at t = {rec['t']:g} "
                                     f"follows one at t = {prev:g}: records must be in time order")
                prev = rec["t"]
                out.append(rec)
    if not ended:
        raise TraceError(f"{path}: a corrupt MCAP trace (it ends before its data section does)")
    if len(metas) != 1:
        raise TraceError(f"{path}: not a certexplain trace (it has {len(metas)} {META!r} metadata "
                         "records, not one)")
    h = metas[0]
    if h.get("format") not in FORMATS:
        raise TraceError(f"{path}: not a certexplain trace (format {h.get('format')!r})")
    bad = [k for k in ("envelope", "version", "digest") if not h.get(k)]
    if bad:
        raise TraceError(f"{path}: not a certexplain trace (its header has no {bad[0]})")
    return {k: h[k] for k in ("format", "envelope", "version", "digest")}, out


def _tick(path: Path, k: int, msg) -> dict:
    try:
        rec = json_value(msg.data)
    except (ValueError, RecursionError, StateError):
        raise TraceError(f"{path}: {TICK} message {k}: corrupt record (not JSON)") from None
    problem = record_problem(rec)
    if problem:
        raise TraceError(f"{path}: {TICK} message {k}: not a decision record: {problem}")
    if msg.log_time != round(rec["t"] * 1e9):
        raise TraceError(f"{path}: {TICK} message {k}: log time {msg.log_time} ns is not its "
                         f"record's t = {rec['t']:g} s")
    return rec


class MCAPTrace:
    """An MCAP trace opened for reading: the interface of trace.Trace (iteration in time
    order, at(t), last(), latest_with), the records of its `/certexplain/tick` channel."""

    def __init__(self, path: Path, header_: dict, records: list[dict], envelope=None):
        self.path = path
        self.header = header_
        self.records_list = records
        self.envelope = envelope
        self.notes: list[str] = []
        self.torn = None
        self.warnings: list[str] = []
        self._t = np.array([r["t"] for r in records], dtype=float)

    redecide = Trace.redecide
    _decide = Trace._decide

    def __len__(self) -> int:
        return len(self.records_list)

    def __iter__(self):
        return iter([dict(r) for r in self.records_list])

    def records(self) -> list[dict]:
        return list(self)

    def times(self) -> np.ndarray:
        return self._t

    def first(self) -> dict | None:
        return self.redecide(dict(self.records_list[0])) if self.records_list else None

    def last(self) -> dict | None:
        return self.redecide(dict(self.records_list[-1])) if self.records_list else None

    def at(self, t: float) -> dict | None:
        i = bisect_right(self._t, t)
        return self.redecide(dict(self.records_list[i - 1])) if i else None

    def latest_with(self, behaviour: str, t: float, limit: int | None = None) -> dict | None:
        for i in range(bisect_right(self._t, t) - 1, -1, -1):
            rec = self.records_list[i]
            decided = rec["behaviour"] if self.envelope is None else self._decide(rec).behaviour
            if decided == behaviour:
                return self.redecide(dict(rec))
        return None


def is_mcap_trace(path: Path) -> bool:
    """Whether `path` is a readable certexplain MCAP trace (a writer may replace it)."""
    try:
        open_mcap_trace(path)
    except (TraceError, OSError, ValueError):
        return False
    return True


def open_mcap_trace(path: str | Path, envelope=None) -> MCAPTrace:
    """Open an MCAP trace; with an envelope, refuse one recorded under a different digest."""
    _mcap()
    path = Path(path)
    if not path.exists():
        raise TraceError(f"{path}: no such trace file")
    if not path.is_file():
        raise TraceError(f"{path}: is not a regular file, not a trace file")
    h, recs = _scan(path)
    if envelope is not None and h.get("digest") != envelope.digest:
        raise TraceError(f"{path}: recorded under envelope {h.get('envelope')!r} "
                         f"{h.get('version')} (digest {str(h.get('digest'))[:12]}), but the loaded "
                         f"envelope {envelope.id!r} {envelope.version} has digest "
                         f"{envelope.digest[:12]}: explanations would not be grounded in the P it ran under")
    return MCAPTrace(path, h, recs, envelope)


def read_columns(s, spec):
    """A replay slice of an MCAP trace (its whole tick channel) as the columns of
    fleet.columns, read as the exact JSON Lines reader reads the same records."""
    from .columns import _jsonl_lines
    recs = open_mcap_trace(s.path).records_list
    buf = b"".join(json.dumps(r, separators=(",", ":"), allow_nan=False).encode() + b"\n" for r in recs)
    return _jsonl_lines(buf, spec, s.path, 0)
