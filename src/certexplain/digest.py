"""The spec's two digests: its safety content, and its dialogue vocabulary.

The **safety digest** covers everything the controller, the engines and the proofs read;
traces and proof certificates name it. The **vocabulary digest** covers the rest: the
`[lexicon]`, every `doc`, `[envelope].description`, each constraint's `says` and `about`,
and keys the loader ignores. So editing how the robot speaks never makes a trace or a
certificate stale, and editing what it does always does. The two contents partition the
spec: every key is in exactly one of them. A parameter written as a bare value counts as
`{ value = ... }` (formatting never counts)."""
from __future__ import annotations

import hashlib
import json

SAFETY_FORMAT = "certexplain-safety/1"
VOCABULARY_FORMAT = "certexplain-vocabulary/1"

# section -> keys of each entry that are safety content (None: the whole section)
_SAFE_ENTRY = {
    "parameters": {"value", "type", "unit", "range"},
    "constraints": {"holds"},
    "behaviours": {"requires", "fallback", "terminal"},
}
_SAFE_VARIABLE = {"type", "range", "values", "unit", "actionable", "cost", "uncertainty"}
_SAFE_ITEM = {"assumptions": {"id", "holds"}, "properties": {"id", "claim"}}
_SAFE_TABLE = {"envelope": {"id", "version"}, "policy": {"nominal"}}


def _split(value, keep: set) -> tuple[object, object]:
    """(the kept keys of a table, the other keys); a non-table is all safety content."""
    if not isinstance(value, dict):
        return value, None
    safe = {k: v for k, v in value.items() if k in keep}
    rest = {k: v for k, v in value.items() if k not in keep}
    return safe, rest or None


def split(data: dict) -> tuple[dict, dict]:
    """(safety content, vocabulary content) of a spec as TOML reads it."""
    safe: dict = {}
    rest: dict = {}

    def put(target, path, value):
        if value is None:
            return
        t = target
        for k in path[:-1]:
            t = t.setdefault(k, {})
        t[path[-1]] = value

    for section, body in data.items():
        if section in _SAFE_TABLE:
            s, r = _split(body, _SAFE_TABLE[section])
            put(safe, [section], s)
            put(rest, [section], r)
        elif section in _SAFE_ENTRY and isinstance(body, dict):
            for name, entry in body.items():
                if section == "parameters" and not isinstance(entry, dict):
                    entry = {"value": entry}
                s, r = _split(entry, _SAFE_ENTRY[section])
                put(safe, [section, name], s)
                put(rest, [section, name], r)
        elif section == "state" and isinstance(body, dict):
            for group, table in body.items():
                if not isinstance(table, dict):
                    put(safe, [section, group], table)
                    continue
                for name, var in table.items():
                    s, r = _split(var, _SAFE_VARIABLE)
                    put(safe, [section, group, name], s)
                    put(rest, [section, group, name], r)
        elif section == "collections" and isinstance(body, dict):
            for name, coll in body.items():
                if not isinstance(coll, dict):
                    put(safe, [section, name], coll)
                    continue
                s, r = _split(coll, {"max", "define", "absent"})
                put(safe, [section, name], s)
                put(rest, [section, name], r if r is None else {k: v for k, v in r.items() if k != "vars"} or None)
                for f, var in (coll.get("vars") or {}).items() if isinstance(coll.get("vars"), dict) else ():
                    s, r = _split(var, _SAFE_VARIABLE)
                    put(safe, [section, name, "vars", f], s)
                    put(rest, [section, name, "vars", f], r)
                if "vars" in coll and not isinstance(coll["vars"], dict):
                    put(safe, [section, name, "vars"], coll["vars"])
        elif section in _SAFE_ITEM and isinstance(body, list):
            pairs = [_split(item, _SAFE_ITEM[section]) for item in body]
            safe[section] = [s for s, _ in pairs]
            if any(r for _, r in pairs):
                rest[section] = [r or {} for _, r in pairs]
        elif section == "lexicon":
            rest[section] = body
        else:                                   # [define], and anything the loader refuses
            safe[section] = body
    return safe, rest


def _sha256(tag: str, content: dict) -> str:
    blob = json.dumps({"format": tag, "content": content}, sort_keys=True, separators=(",", ":"),
                      ensure_ascii=False, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def digests(data: dict) -> tuple[str, str]:
    """(safety digest, vocabulary digest) of a spec, each a sha256 hex string."""
    safe, rest = split(data)
    return _sha256(SAFETY_FORMAT, safe), _sha256(VOCABULARY_FORMAT, rest)
