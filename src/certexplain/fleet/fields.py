"""Reading a few fields of serialized ROS messages without deserializing whole messages.

For each topic, the mapped field paths ("twist.twist.linear.x", "ranges[0]") are compiled,
from the message definitions in the bag's typestore (rosbags), into one straight-line
function over the raw bytes: it skips what precedes each field (strings and sequences by
their length prefixes) and unpacks only the fields asked for. CDR (ROS 2) aligns every
primitive to its size from the start of the payload, after a 4-byte encapsulation header
that also gives the byte order; ROS 1 packs fields with no alignment. The layout rules are
rosbags' own (`rosbags.serde.cdr`, `rosbags.serde.ros1`), and the tests check every
compiled reader against rosbags' full deserializer."""
from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field

from rosbags.interfaces import Nodetype

SIZES = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
         "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8}
FORMATS = {"bool": "?", "byte": "b", "char": "B", "int8": "b", "uint8": "B", "int16": "h",
           "uint16": "H", "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q",
           "float32": "f", "float64": "d"}
NUMERIC = set(SIZES) - {"bool"}
SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


class FieldError(Exception):
    """A field path that does not name a readable field of the message type."""


@dataclass
class _Node:
    """The part of one message (or element) that the mapped paths read."""
    targets: list[int] = field(default_factory=list)          # leaf: output slots
    children: dict[str, "_Node"] = field(default_factory=dict)
    items: dict[int, "_Node"] = field(default_factory=dict)    # array / sequence elements


def _fields(ts, typename: str):
    if typename not in ts.fielddefs:
        raise FieldError(f"message type {typename!r} has no definition in the bag")
    return ts.get_msgdef(typename).fields


def _describe(ts, desc) -> str:
    kind, what = desc
    if kind == Nodetype.BASE:
        return what[0]
    if kind == Nodetype.NAME:
        return f"a {what} message"
    sub, n = what
    inner = sub[1][0] if sub[0] == Nodetype.BASE else sub[1]
    return f"an array of {n} {inner}" if kind == Nodetype.ARRAY else f"a sequence of {inner}"


def leaf_type(ts, msgtype: str, path: str) -> str:
    """The base type ('float64', 'bool', 'string', ...) at the end of `path`; FieldError
    names the first segment that does not fit. A whole array is refused for now: once
    collections exist (issue 7), an array field will map to a collection's members."""
    desc = (Nodetype.NAME, msgtype)
    seen = []
    for seg in path.split("."):
        m = SEGMENT.match(seg)
        if m is None:
            raise FieldError(f"{seg!r} is not a field name (optionally with an [index])")
        name, index = m.group(1), m.group(2)
        where = ".".join(seen) or msgtype
        if desc[0] != Nodetype.NAME:
            raise FieldError(f"{where} is {_describe(ts, desc)}; it has no field {name!r}")
        fields = dict(_fields(ts, desc[1]))
        if name not in fields:
            raise FieldError(f"{desc[1]} has no field {name!r} (fields: {', '.join(fields)})")
        desc = fields[name]
        seen.append(seg)
        if index is not None:
            if desc[0] not in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                raise FieldError(f"{'.'.join(seen[:-1] + [name])} is {_describe(ts, desc)}, "
                                 f"not an array: [{index}] cannot apply")
            sub, n = desc[1]
            if desc[0] == Nodetype.ARRAY and int(index) >= n:
                raise FieldError(f"{name}[{index}] is beyond the array's {n} elements")
            if desc[0] == Nodetype.SEQUENCE and n and int(index) >= n:
                raise FieldError(f"{name}[{index}] is beyond the sequence's bound of {n}")
            desc = sub
    if desc[0] == Nodetype.BASE:
        base = desc[1][0]
        if base != "string" and base not in SIZES:
            raise FieldError(f"{path} is {base}, which certexplain cannot read")
        return base
    if desc[0] == Nodetype.NAME:
        names = ", ".join(n for n, _ in _fields(ts, desc[1]))
        raise FieldError(f"{path} is {_describe(ts, desc)}, not a number, bool or string: "
                         f"name one of its fields ({names})")
    raise FieldError(f"{path} is {_describe(ts, desc)}: name one element, as {path}[0]")


class _Gen:
    """Emits the straight-line reader. The position is `p` (from the payload start) plus a
    pending static advance `k`; `m`/`r` say what is known statically: p + k = r (mod m)."""

    def __init__(self, ts, ros1: bool, order: str):
        self.ts, self.ros1, self.order = ts, ros1, order
        self.base = 0 if ros1 else 4
        self.lines: list[str] = []
        self.depth = 1
        self.m, self.r, self.k = 8, 0, 0
        self.names: dict[str, object] = {}
        self.counter = 0

    # emission helpers ---------------------------------------------------------
    def emit(self, line: str) -> None:
        self.lines.append("    " * self.depth + line)

    def unpack(self, fmt: str) -> str:
        name = f"U{ord(fmt)}"
        self.names.setdefault(name, struct.Struct(self.order + fmt).unpack_from)
        return name

    def fresh(self, stem: str) -> str:
        self.counter += 1
        return f"{stem}{self.counter}"

    def off(self, extra: int = 0) -> str:
        return f"p + {self.base + self.k + extra}"

    def flush(self) -> None:
        if self.k:
            self.emit(f"p += {self.k}")
            self.k = 0

    def unknown(self) -> None:
        self.m, self.r = 1, 0

    def advance(self, n: int) -> None:
        self.k += n
        self.r = (self.r + n) % self.m

    def align(self, a: int) -> None:
        if self.ros1 or a == 1:
            return
        if a <= self.m:
            self.advance((-self.r) % a)
        else:
            self.flush()
            self.emit(f"p = (p + {a - 1}) & -{a}")
            self.m, self.r = a, 0

    def count(self) -> str:
        """Read a uint32 length prefix; returns its variable."""
        self.align(4)
        n = self.fresh("n")
        self.emit(f"{n} = {self.unpack('I')}(raw, {self.off()})[0]")
        self.emit(f"if {n} > len(raw): raise ValueError('length prefix beyond the message')")
        self.advance(4)
        return n

    def loop(self, n: str, body) -> None:
        """for j in range(n): body(j) -- the body starts and ends with nothing known."""
        self.flush()
        j = self.fresh("j")
        self.emit(f"for {j} in range({n}):")
        self.depth += 1
        self.unknown()
        body(j)
        self.flush()
        self.depth -= 1
        self.unknown()

    # skipping -------------------------------------------------------------------
    def skip(self, desc) -> None:
        kind, what = desc
        if kind == Nodetype.BASE:
            if what[0] == "string":
                self.string(None)
            else:
                s = self.size(what[0])
                self.align(s)
                self.advance(s)
        elif kind == Nodetype.NAME:
            for _, d in _fields(self.ts, what):
                self.skip(d)
        elif kind == Nodetype.ARRAY:
            sub, n = what
            if sub[0] == Nodetype.BASE and sub[1][0] != "string":
                s = self.size(sub[1][0])
                self.align(s)
                self.advance(s * n)
            else:
                self.loop(str(n), lambda j: self.skip(sub))
        else:
            self.sequence(what[0], _Node(), to_end=True)

    def size(self, base: str) -> int:
        if base not in SIZES:
            raise FieldError(f"type {base} cannot be read")
        return SIZES[base]

    # reading ----------------------------------------------------------------------
    def string(self, node: _Node | None) -> None:
        self.align(4)
        off = self.off()
        n = self.fresh("n")
        self.emit(f"{n} = {self.unpack('I')}(raw, {off})[0]")
        if node is not None and node.targets:
            end = f"{off} + 4 + {n}" + ("" if self.ros1 else " - 1")
            first = f"v{node.targets[0]}"
            self.emit(f"{first} = bytes(raw[{off} + 4:{end}]).decode('utf-8', 'replace')")
            for t in node.targets[1:]:
                self.emit(f"v{t} = {first}")
        self.emit(f"p += {self.k + 4} + {n}")
        self.k = 0
        self.unknown()

    def primitive(self, base: str, node: _Node) -> None:
        s = self.size(base)
        self.align(s)
        first = f"v{node.targets[0]}"
        self.emit(f"{first} = {self.unpack(FORMATS[base])}(raw, {self.off()})[0]")
        for t in node.targets[1:]:
            self.emit(f"v{t} = {first}")
        self.advance(s)

    def struct(self, typename: str, need: dict[str, _Node], to_end: bool) -> None:
        fields = _fields(self.ts, typename)
        last = max((i for i, (n, _) in enumerate(fields) if n in need), default=-1)
        for i, (name, desc) in enumerate(fields):
            if i > last and not to_end:
                break
            node = need.get(name)
            if node is None:
                self.skip(desc)
            else:
                self.read(desc, node, to_end or i < last)

    def read(self, desc, node: _Node, to_end: bool) -> None:
        kind, what = desc
        if kind == Nodetype.BASE:
            if what[0] == "string":
                self.string(node)
            else:
                self.primitive(what[0], node)
        elif kind == Nodetype.NAME:
            self.struct(what, node.children, to_end)
        elif kind == Nodetype.ARRAY:
            sub, n = what
            if sub[0] == Nodetype.BASE and sub[1][0] != "string":
                s = self.size(sub[1][0])
                self.align(s)
                for i, item in sorted(node.items.items()):
                    first = f"v{item.targets[0]}"
                    self.emit(f"{first} = {self.unpack(FORMATS[sub[1][0]])}(raw, {self.off(i * s)})[0]")
                    for t in item.targets[1:]:
                        self.emit(f"v{t} = {first}")
                self.advance(s * n)
            else:
                stop = n if to_end else max(node.items) + 1
                self.loop(str(stop), lambda j: self.element(sub, node, j))
        else:
            self.sequence(what[0], node, to_end)

    def element(self, sub, node: _Node, j: str) -> None:
        """One element of a non-primitive array/sequence: read it if it is asked for."""
        for n, (i, item) in enumerate(sorted(node.items.items())):
            self.emit(f"{'if' if n == 0 else 'elif'} {j} == {i}:")
            self.depth += 1
            self.read(sub, item, to_end=True)
            self.flush()
            self.depth -= 1
            self.unknown()
        if node.items:
            self.emit("else:")
            self.depth += 1
        self.skip(sub)
        self.flush()
        if node.items:
            self.depth -= 1
        self.unknown()

    def sequence(self, sub, node: _Node, to_end: bool) -> None:
        n = self.count()
        if sub[0] == Nodetype.BASE and sub[1][0] != "string":
            s = self.size(sub[1][0])
            self.flush()
            if s == 8 and not self.ros1:
                self.emit(f"if {n}: p = (p + 7) & -8")
            for i, item in sorted(node.items.items()):
                first = f"v{item.targets[0]}"
                self.emit(f"if {n} > {i}: {first} = {self.unpack(FORMATS[sub[1][0]])}"
                          f"(raw, p + {self.base + i * s})[0]")
                for t in item.targets[1:]:
                    self.emit(f"if {n} > {i}: v{t} = {first}")
            self.emit(f"p += {n} * {s}" if s > 1 else f"p += {n}")
            if self.ros1:
                self.unknown()
            else:
                self.m, self.r = min(s, 4), 0
            return
        stop = n if to_end or not node.items else f"min({n}, {max(node.items) + 1})"
        self.loop(stop, lambda j: self.element(sub, node, j))


def compile_reader(ts, msgtype: str, paths: list[str], *, ros1: bool = False):
    """A function raw -> tuple of the paths' values (None where a sequence is too short).

    Raises FieldError for a path that names no readable field. The function raises
    struct.error, IndexError or ValueError on a message too short for its own length
    prefixes or with an unknown CDR encapsulation."""
    root = _Node()
    for slot, path in enumerate(paths):
        leaf_type(ts, msgtype, path)
        node = root
        for seg in path.split("."):
            name, index = SEGMENT.match(seg).groups()
            node = node.children.setdefault(name, _Node())
            if index is not None:
                node = node.items.setdefault(int(index), _Node())
        node.targets.append(slot)
    outs = ", ".join(f"v{i}" for i in range(len(paths))) + ("," if len(paths) == 1 else "")
    funcs: dict[str, object] = {}
    for order in (">", "<") if not ros1 else ("<",):
        g = _Gen(ts, ros1, order)
        g.struct(msgtype, root.children, to_end=False)
        head = ["def read(raw):"]
        if order == "<" and not ros1:               # the encapsulation: little-endian, or else
            head.append("    if raw[1] != 1 or raw[0]: return other(raw)")
        head.append("    p = 0")
        if paths:
            head.append("    " + " = ".join(f"v{i}" for i in range(len(paths))) + " = None")
        src = "\n".join(head + g.lines + [f"    return ({outs})"])
        ns = dict(g.names, other=funcs.get(">"))
        exec(compile(src, f"<certexplain reader {msgtype}>", "exec"), ns)   # noqa: S102
        fn = ns["read"]
        if order == ">":
            be = fn

            def fn(raw, be=be):
                if raw[0] != 0 or raw[1] != 0:
                    raise ValueError("not a CDR message (unknown encapsulation)")
                return be(raw)
        funcs[order] = fn
    return funcs["<"]
