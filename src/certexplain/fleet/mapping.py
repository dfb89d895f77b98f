"""The ingest mapping: which bag topic and message field gives each state variable.

```toml
[ingest]
rate = 10.0        # ticks per second, from the first message's time (t = 0 there)
max_age = 0.5      # a reading older than this (s) is missing -> fail-safe
[ingest.map]
"human.x" = { topic = "/worker/pose", field = "point.x" }
"env.occluder" = { topic = "/perception/occluder", field = "data", max_age = 1.5 }   # its own
[ingest.constant]
"robot.load" = 300.0
```

Every problem is a MappingError naming the file and line of the entry at fault."""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..state import reading_problem
from .errors import MappingError

FIELD_PATH = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?)*$")
INGEST_KEYS = {"rate", "max_age", "map", "constant"}
MIN_RATE, MAX_RATE = 0.001, 10_000.0     # ticks per second
MAX_AGE = 86_400.0                       # seconds (a day)
SOURCE_KEYS = {"topic", "field", "max_age"}


@dataclass(frozen=True)
class Source:
    """One mapped variable: the topic and the field path inside its messages."""
    var: str
    topic: str
    field: str
    where: str                      # "mapping.toml:7", for error messages
    max_age: float                  # seconds; the entry's own, else [ingest] max_age


@dataclass
class Mapping:
    path: Path
    rate: float
    max_age: float
    sources: dict[str, Source] = field(default_factory=dict)
    constants: dict[str, object] = field(default_factory=dict)

    def topics(self) -> dict[str, list[Source]]:
        """Mapped topics, each with its sources in mapping order."""
        out: dict[str, list[Source]] = {}
        for s in self.sources.values():
            out.setdefault(s.topic, []).append(s)
        return out


class _Lines:
    """Finds the line of a key (or a table header) in TOML text, for file:line messages."""

    def __init__(self, text: str):
        self.lines = text.splitlines()

    def find(self, section: str, key: str | None = None) -> int | None:
        current = None
        head = None
        for i, raw in enumerate(self.lines, 1):
            line = raw.strip()
            if line.startswith("["):
                current = _norm(line.split("#", 1)[0].strip().strip("[]").strip())
                if current == section and head is None:
                    head = i
                if key is not None and current == _norm(f"{section}.\"{key}\""):
                    return i
                continue
            if key is not None and current == section and re.match(
                    rf"^(\"{re.escape(key)}\"|'{re.escape(key)}'|{re.escape(key)})\s*=", line):
                return i
        return head


def _norm(header: str) -> str:
    return re.sub(r"\s*\.\s*", ".", header.replace("'", "\""))


def load_mapping(path: str | Path, spec) -> Mapping:
    """Read and check a mapping file against the envelope's variables."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise MappingError(f"{path}: cannot read the mapping: {e.strerror}") from None
    except UnicodeDecodeError:
        raise MappingError(f"{path}: the mapping is not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(e))
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(e))
        loc = f"{path}:{m.group(1)}:{m.group(2)}" if m else str(path)
        raise MappingError(f"{loc}: TOML syntax: {msg}") from None
    loc = _Lines(text)

    def at(section: str, key: str | None = None) -> str:
        line = loc.find(section, key)
        return f"{path}:{line}" if line else str(path)

    extra = sorted(set(data) - {"ingest"})
    if extra:
        raise MappingError(f"{at(extra[0])}: unknown section [{extra[0]}] (a mapping has [ingest], "
                           "[ingest.map] and [ingest.constant])")
    ingest = data.get("ingest")
    if not isinstance(ingest, dict):
        raise MappingError(f"{path}: an [ingest] table with rate and max_age is required")
    for k in ingest:
        if k not in INGEST_KEYS:
            raise MappingError(f"{at('ingest', k)}: [ingest] has no key {k!r} "
                               f"(keys: {', '.join(sorted(INGEST_KEYS))})")
    rate = _positive(ingest, "rate", "ticks per second", at, MIN_RATE, MAX_RATE)
    max_age = _positive(ingest, "max_age", "seconds", at, 0, MAX_AGE)
    mapping = Mapping(path, rate, max_age)

    table = ingest.get("map", {})
    if not isinstance(table, dict):
        raise MappingError(f"{at('ingest', 'map')}: [ingest.map] is a table of variables")
    for var, entry in table.items():
        where = at("ingest.map", var)
        _check_variable(spec, var, where)
        # Collections (issue 7) will map an array field to the members of a collection here.
        if not isinstance(entry, dict):
            raise MappingError(f"{where}: {var!r}: expected {{ topic = \"/name\", field = \"a.b\" }}, "
                               f"got {entry!r}")
        unknown = sorted(set(entry) - SOURCE_KEYS)
        if unknown:
            raise MappingError(f"{where}: {var!r}: unknown key {unknown[0]!r} (keys: topic, field, max_age)")
        topic, fpath = entry.get("topic"), entry.get("field")
        if not isinstance(topic, str) or not topic:
            raise MappingError(f"{where}: {var!r}: topic must be a topic name such as \"/robot/odom\"")
        if not isinstance(fpath, str) or not FIELD_PATH.match(fpath):
            raise MappingError(f"{where}: {var!r}: field must be a field path such as "
                               f"\"twist.twist.linear.x\" or \"ranges[0]\", got {fpath!r}")
        age = entry.get("max_age", max_age)
        if isinstance(age, bool) or not isinstance(age, (int, float)) or not math.isfinite(age) or age <= 0:
            raise MappingError(f"{where}: {var!r}: max_age must be a positive number of seconds, got {age!r}")
        if age > MAX_AGE:
            raise MappingError(f"{where}: {var!r}: max_age must be at most {MAX_AGE:g} seconds, got {age!r}")
        mapping.sources[var] = Source(var, topic, fpath, where, float(age))

    consts = ingest.get("constant", {})
    if not isinstance(consts, dict):
        raise MappingError(f"{at('ingest', 'constant')}: [ingest.constant] is a table of variables")
    for var, value in consts.items():
        where = at("ingest.constant", var)
        _check_variable(spec, var, where)
        if var in mapping.sources:
            raise MappingError(f"{where}: {var!r} is both mapped ({mapping.sources[var].where}) "
                               "and constant; give it one source")
        problem = reading_problem(spec.variables[var], value)
        if problem:
            raise MappingError(f"{where}: {var!r}: the constant is not a valid reading: {problem}")
        mapping.constants[var] = value
    return mapping


def _positive(table: dict, key: str, unit: str, at, low: float, high: float) -> float:
    """A positive number in [low, high] (low exclusive when 0)."""
    v = table.get(key)
    if v is None:
        raise MappingError(f"{at('ingest')}: [ingest] needs {key} = <{unit}>")
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise MappingError(f"{at('ingest', key)}: {key} must be a positive number of {unit}, got {v!r}")
    if not low <= v <= high:
        raise MappingError(f"{at('ingest', key)}: {key} must be between {low:g} and {high:g} "
                           f"{unit}, got {v!r}")
    return float(v)


def _check_variable(spec, var: str, where: str) -> None:
    if var not in spec.variables:
        raise MappingError(f"{where}: {var!r} names no variable of envelope {spec.id!r} "
                           f"(variables: {', '.join(spec.variables)})")
