"""States: reading them from JSON, flattening, and saying what is wrong with a reading."""
from __future__ import annotations

import json
import math
from pathlib import Path

from .errors import StateError


def flatten(data: dict, prefix: str = "") -> dict:
    """{"human": {"x": 1}} -> {"human.x": 1}; flat dotted keys pass through."""
    out = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def normalize(spec, state, source: str = "state") -> dict:
    """A flat dict whose keys all name variables; StateError otherwise (never a guess)."""
    if not isinstance(state, dict):
        raise StateError(f"{source}: a state is a JSON object of variable values, "
                         f"got {type(state).__name__}")
    flat = flatten(state) if any(isinstance(v, dict) for v in state.values()) else state
    unknown = [k for k in flat if k not in spec.variables]
    if unknown:
        raise StateError(f"{source}: {unknown[0]!r} names no variable of envelope {spec.id!r} "
                         f"(variables: {', '.join(spec.variables)})")
    return flat


def read_state_file(path: str, spec) -> dict:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise StateError(f"{path}: cannot read state: {e.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise StateError(f"{path}:{e.lineno}:{e.colno}: not JSON: {e.msg}") from None
    return normalize(spec, data, path)


def reading_problem(var, value) -> str | None:
    """Why a reading is unusable, or None when it is a valid value of var."""
    kind = var.type.kind
    if value is None:
        return "missing"
    if kind in ("real", "int"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"expected a number, got {type(value).__name__} {value!r}"
        if kind == "int" and not isinstance(value, int):
            return f"expected an integer, got {value!r}"
        if isinstance(value, float) and math.isnan(value):
            return "NaN"
        lo, hi = var.range
        if not lo <= value <= hi:
            return f"{value!r} is outside the range [{lo}, {hi}]"
        return None
    if kind == "bool":
        return None if isinstance(value, bool) else f"expected true/false, got {value!r}"
    if not isinstance(value, str) or value not in var.type.values:
        return f"{value!r} is not one of {', '.join(var.type.values)}"
    return None


def input_errors(spec, state: dict, names=None) -> list[dict]:
    """[{variable, problem, constraints}] for every unusable reading (fail-safe report)."""
    out = []
    for name in (names if names is not None else spec.variables):
        var = spec.variables[name]
        problem = reading_problem(var, state.get(name))
        if problem:
            out.append({"variable": name, "problem": problem,
                        "constraints": [c.id for c in spec.constraints.values() if name in c.variables]})
    return out


def jsonable(value):
    """A state value as JSON can carry it (NaN/inf as strings, never silently)."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
