"""States: reading them from JSON, flattening, and saying what is wrong with a reading.

Readings enter here (`normalize`, `read_state_file`), so that the controller and the
engines see one representation: numpy scalars become the Python value they hold, and a
number no float64 can hold is a bad reading (fail-safe), never an exception."""
from __future__ import annotations

import json
import math
import sys

import numpy as np

from .errors import StateError

MAX_STATE_BYTES = 16 * 2**20          # a state file larger than this is refused
MAX_NESTING = 32                      # nesting depth of a state's JSON objects
MAX_INT_DIGITS = 4300                 # longer integer literals are unrepresentable readings
_PLAIN = frozenset((float, int, str, bool, type(None)))


class Unrepresentable:
    """A number no float64 can hold (e.g. an integer literal of thousands of digits):
    kept as a bad reading, so that every constraint reading it is violated."""
    __slots__ = ("text",)

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return shorten(self.text)

    def __eq__(self, other) -> bool:
        return isinstance(other, Unrepresentable) and other.text == self.text

    def __hash__(self) -> int:
        return hash(self.text)


class BadReading:
    """A reading known to be unusable, with the reason (e.g. a collection's member list that
    holds more than `max` members, as its count reaches the solvers)."""
    __slots__ = ("problem",)

    def __init__(self, problem: str):
        self.problem = problem

    def __repr__(self) -> str:
        return f"<unusable: {self.problem}>"


def shorten(text: str, limit: int = 40) -> str:
    """A long literal cut to its ends, with its length: '123456789012…567890 (4301 digits)'."""
    if len(text) <= limit:
        return text
    digits = sum(ch.isdigit() for ch in text)
    what = f"{digits} digits" if digits == len(text.lstrip("+-")) else f"{len(text)} characters"
    return f"{text[:12]}…{text[-6:]} ({what})"


def is_number(value) -> bool:
    """A numeric reading: Python or numpy int/float, never a bool."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def is_integral(value) -> bool:
    """A reading for an int variable: an integer, or a float with an integral value (3.0)."""
    return is_number(value) and (isinstance(value, (int, np.integer)) or float(value).is_integer())


def as_float(value) -> float:
    """float(value) of a numeric reading, or NaN where no float64 holds it (10**400): a bad
    reading either way, never an OverflowError."""
    try:
        return float(value)
    except OverflowError:
        return math.nan


def plain(state: dict) -> bool:
    """Whether every value is a plain Python reading (no numpy scalar, nothing to convert)."""
    return _PLAIN.issuperset(map(type, state.values()))


def reading(value):
    """A reading as the controller computes with it: numpy scalars as the Python value they
    hold (np.float32(0.35) is the float64 0.3499999940395355), a numpy float that float64
    cannot hold exactly as Unrepresentable; anything else unchanged."""
    if isinstance(value, np.generic):
        if isinstance(value, np.bool_):
            return bool(value)
        if isinstance(value, np.integer):
            return int(value)
        if isinstance(value, np.floating):
            f = float(value)
            return f if f == value or math.isnan(f) else Unrepresentable(repr(value))
        if isinstance(value, np.str_):
            return str(value)
    return value


def flatten(data: dict, prefix: str = "", leaves=()) -> dict:
    """{"human": {"x": 1}} -> {"human.x": 1}; flat dotted keys pass through. A reading
    given twice (flat and nested) is refused, never resolved by order. An object under a
    key in `leaves` (a variable) is a reading itself ({"lo", "hi"}, {"value", "pm"})."""
    out: dict = {}
    stack = [(prefix, iter(data.items()))]
    while stack:
        pre, items = stack[-1]
        for k, v in items:
            key = f"{pre}{k}"
            if isinstance(v, dict) and key not in leaves:
                if len(stack) >= MAX_NESTING:
                    raise StateError(f"objects nested more than {MAX_NESTING} deep")
                stack.append((key + ".", iter(v.items())))
                break
            if key in out:
                raise StateError(f"{key!r} is given twice")
            out[key] = v
        else:
            stack.pop()
    return out


def _no_duplicates(pairs):
    seen = {}
    for k, v in pairs:
        if k in seen:
            raise StateError(f"key {k!r} appears twice")
        seen[k] = v
    return seen


def _int_literal(text: str):
    digits = len(text) - (text[0] == "-")
    return int(text) if digits <= MAX_INT_DIGITS else Unrepresentable(text)


_DECODER = json.JSONDecoder(object_pairs_hook=_no_duplicates, parse_int=_int_literal)


def json_value(text: str | bytes):
    """json.loads as readings need it: a key given twice is refused (StateError), an integer
    literal too long for Python is kept as Unrepresentable; otherwise json's own errors
    (ValueError, including bad UTF-8; RecursionError for nesting too deep)."""
    if isinstance(text, (bytes, bytearray)):
        text = text.decode("utf-8")
    return _DECODER.decode(text)


def parse_json(text: str | bytes, where: str):
    """JSON text -> value, every failure a StateError naming `where` (line:col when known)."""
    try:
        return json_value(text)
    except json.JSONDecodeError as e:
        raise StateError(f"{where}:{e.lineno}:{e.colno}: not JSON: {e.msg}") from None
    except UnicodeDecodeError as e:
        raise StateError(f"{where}: not UTF-8 text (byte {e.start})") from None
    except RecursionError:
        raise StateError(f"{where}: not a state: arrays or objects nested too deeply") from None
    except StateError as e:
        raise StateError(f"{where}: {e}") from None


def normalize(spec, state, source: str = "state") -> dict:
    """A flat dict whose keys all name variables, readings as `reading` makes them;
    StateError otherwise (never a guess)."""
    if not isinstance(state, dict):
        raise StateError(f"{source}: a state is a JSON object of variable values, "
                         f"got {type(state).__name__}")
    try:
        flat = flatten(state, leaves=spec.variables) \
            if any(isinstance(v, dict) for v in state.values()) else state
    except StateError as e:
        raise StateError(f"{source}: {e}") from None
    if getattr(spec, "collections", None) and spec.layout is None:
        from .members import fold
        flat = fold(spec, flat, source)
        unknown = [k for k in flat if k not in spec.variables and k not in spec.collections]
    else:
        unknown = [k for k in flat if k not in spec.variables]
    if unknown:
        raise StateError(f"{source}: {shorten(repr(unknown[0]))} names no variable of envelope "
                         f"{spec.id!r} (variables: {', '.join(spec.variables)})")
    if not plain(flat):
        flat = {k: reading(v) for k, v in flat.items()}
    elif flat.__class__ is not dict:
        flat = dict(flat)
    return flat


def read_state_file(path: str, spec) -> dict:
    """A state from a JSON file, checked as `normalize` checks a state; `-` reads standard
    input (named `<stdin>` in errors)."""
    if path == "-":
        stream = getattr(sys.stdin, "buffer", sys.stdin)
        raw = stream.read(MAX_STATE_BYTES + 1)
        if len(raw) > MAX_STATE_BYTES:
            raise StateError(f"<stdin>: larger than {MAX_STATE_BYTES // 2**20} MiB: not a state")
        return normalize(spec, parse_json(raw, "<stdin>"), "<stdin>")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_STATE_BYTES + 1)
    except OSError as e:
        raise StateError(f"{path}: cannot read state: {e.strerror or e}") from None
    if len(raw) > MAX_STATE_BYTES:
        raise StateError(f"{path}: larger than {MAX_STATE_BYTES // 2**20} MiB: not a state")
    return normalize(spec, parse_json(raw, path), path)


def _digits(n: int) -> str:
    n = abs(n)
    if n.bit_length() <= 13_000:
        return f"{len(str(n))} digits"
    return f"about {int(n.bit_length() * 0.30103) + 1} digits"


def show(value) -> str:
    """A reading as a problem message shows it (a huge integer by its length)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"an integer of {_digits(value)}"
    return shorten(repr(value))


def reading_problem(var, value) -> str | None:
    """Why a reading is unusable, or None when it is a valid value of var."""
    kind = var.type.kind
    if value is None:
        return "missing"
    if isinstance(value, BadReading):
        return value.problem
    if kind in ("real", "int"):
        if value.__class__ is dict:                  # an interval reading (readings.py)
            from .readings import box_problem
            return box_problem(var, value)
        if isinstance(value, Unrepresentable):
            return f"{value!r} is beyond float64 (about ±1.8e308): not a usable number"
        if not is_number(value):
            return f"expected a number, got {type(value).__name__} {show(value)}"
        try:
            f = float(value)
        except OverflowError:
            return f"{show(value)} is beyond float64 (about ±1.8e308): not a usable number"
        if math.isnan(f):
            return "NaN"
        if kind == "int" and not is_integral(value):
            return f"expected an integer, got {show(value)}"
        lo, hi = var.range
        if not lo <= value <= hi:
            return f"{show(value)} is outside the range [{lo}, {hi}]"
        return None
    if kind == "bool":
        return None if isinstance(value, bool) else f"expected true/false, got {show(value)}"
    if not isinstance(value, str) or value not in var.type.values:
        return f"{show(value)} is not one of {', '.join(var.type.values)}"
    return None


def input_errors(spec, state: dict, names=None) -> list[dict]:
    """[{variable, problem, constraints}] for every unusable reading (fail-safe report)."""
    out = []
    collections = getattr(spec, "collections", None)
    if collections and spec.layout is None:
        from .members import member_errors
        out += member_errors(spec, state, names)
        names = [n for n in (names if names is not None else spec.variables) if n in spec.variables]
    for name in (names if names is not None else spec.variables):
        var = spec.variables[name]
        problem = reading_problem(var, state.get(name))
        if problem:
            out.append({"variable": name, "problem": problem,
                        "constraints": [c.id for c in spec.constraints.values() if name in c.variables]})
    return out


def jsonable(value):
    """A state value as JSON can carry it (numpy scalars as Python numbers, NaN/inf and
    unusable numbers as strings, never silently)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, Unrepresentable):
        return repr(value)
    if isinstance(value, int) and value.bit_length() > 1024:
        return show(value)
    if isinstance(value, list):                   # a collection's members
        return [jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, BadReading):
        return repr(value)
    return value
