"""States: reading them from JSON, flattening, and saying what is wrong with a reading."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from .errors import StateError


def is_number(value) -> bool:
    """A numeric reading: Python or numpy int/float, never a bool."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def is_integral(value) -> bool:
    """A reading for an int variable: an integer, or a float with an integral value (3.0)."""
    return is_number(value) and (isinstance(value, (int, np.integer)) or float(value).is_integer())


def flatten(data: dict, prefix: str = "") -> dict:
    """{"human": {"x": 1}} -> {"human.x": 1}; flat dotted keys pass through. A reading
    given twice (flat and nested) is refused, never resolved by order."""
    out = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        items = flatten(v, key + ".").items() if isinstance(v, dict) else [(key, v)]
        for kk, vv in items:
            if kk in out:
                raise StateError(f"{kk!r} is given twice")
            out[kk] = vv
    return out


def _no_duplicates(pairs):
    seen = {}
    for k, v in pairs:
        if k in seen:
            raise StateError(f"key {k!r} appears twice")
        seen[k] = v
    return seen


def normalize(spec, state, source: str = "state") -> dict:
    """A flat dict whose keys all name variables; StateError otherwise (never a guess)."""
    if not isinstance(state, dict):
        raise StateError(f"{source}: a state is a JSON object of variable values, "
                         f"got {type(state).__name__}")
    try:
        flat = flatten(state) if any(isinstance(v, dict) for v in state.values()) else state
    except StateError as e:
        raise StateError(f"{source}: {e}") from None
    unknown = [k for k in flat if k not in spec.variables]
    if unknown:
        raise StateError(f"{source}: {unknown[0]!r} names no variable of envelope {spec.id!r} "
                         f"(variables: {', '.join(spec.variables)})")
    return flat


def read_state_file(path: str, spec) -> dict:
    """A state from a JSON file; `-` reads standard input (named `<stdin>` in errors)."""
    if path == "-":
        path, text = "<stdin>", sys.stdin.read()
        return _parse_state(text, path, spec)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise StateError(f"{path}: cannot read state: {e.strerror}") from None
    return _parse_state(text, path, spec)


def _parse_state(text: str, path: str, spec) -> dict:
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as e:
        raise StateError(f"{path}:{e.lineno}:{e.colno}: not JSON: {e.msg}") from None
    except StateError as e:
        raise StateError(f"{path}: {e}") from None
    return normalize(spec, data, path)


def reading_problem(var, value) -> str | None:
    """Why a reading is unusable, or None when it is a valid value of var."""
    kind = var.type.kind
    if value is None:
        return "missing"
    if kind in ("real", "int"):
        if not is_number(value):
            return f"expected a number, got {type(value).__name__} {value!r}"
        if math.isnan(value):
            return "NaN"
        if kind == "int" and not is_integral(value):
            return f"expected an integer, got {value!r}"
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
    """A state value as JSON can carry it (numpy scalars as Python numbers, NaN/inf as
    strings, never silently)."""
    if isinstance(value, (np.generic,)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
