"""Readings known to within a bound (docs/uncertainty.md).

A reading of a real or int variable is a number (then plus or minus the variable's
declared `uncertainty`), `{"lo": a, "hi": b}` or `{"value": v, "pm": u}`. Each stands for
a *box*: the interval of values the true quantity may have, clipped to the variable's
declared range (its physical domain). Box ends are computed so that the box always
contains every real number the reading allows: `v - u` is rounded toward -inf only where
float64 rounded it up (an exact error-free subtraction tells), so `1.25 - 0.05` stays
1.2 and a boundary that holds in exact arithmetic holds here too.

An int variable's box holds the integers of its interval (`{"lo": 2.5, "hi": 4}` is 3..4)."""
from __future__ import annotations

import math

from .state import is_integral, is_number, show

FORMS = (frozenset(("lo", "hi")), frozenset(("value", "pm")))
STEP = 2.0 ** -52


def sub_down(a: float, u: float) -> float:
    """a - u rounded toward -inf (TwoSum: the rounding error of a - u is exact; where it
    is negative, a step of |s| * 2**-52 passes the float below s, as in ir/passes/boxes.py)."""
    s = a - u
    bp = s - a
    e = (a - (s - bp)) + (-u - bp)
    return s - abs(s) * STEP if e < 0 else s


def add_up(a: float, u: float) -> float:
    """a + u rounded toward +inf."""
    s = a + u
    bp = s - a
    e = (a - (s - bp)) + (u - bp)
    return s + abs(s) * STEP if e > 0 else s


def is_box(value) -> bool:
    """A reading written as an interval ({lo, hi} or {value, pm}), valid or not."""
    return value.__class__ is dict


def _number_problem(x) -> str | None:
    if not is_number(x):
        return f"expected a number, got {type(x).__name__} {show(x)}"
    try:
        f = float(x)
    except OverflowError:
        return f"{show(x)} is beyond float64 (about ±1.8e308): not a usable number"
    if not math.isfinite(f):
        return f"{show(x)} is not a finite number"
    return None


def _parts(var, value: dict):
    """(lo, hi) of an interval reading before clipping, or a problem string."""
    keys = frozenset(value)
    if keys not in FORMS:
        return (f"an interval reading is {{\"lo\": a, \"hi\": b}} or {{\"value\": v, \"pm\": u}}, "
                f"got keys {', '.join(sorted(map(str, keys))) or '(none)'}")
    if keys == FORMS[0]:
        for k in ("lo", "hi"):
            p = _number_problem(value[k])
            if p:
                return f"{k}: {p}"
        lo, hi = float(value["lo"]), float(value["hi"])
        if lo > hi:
            return f"lo {show(value['lo'])} is above hi {show(value['hi'])}"
        if var.type.kind == "int":
            lo, hi = math.ceil(lo), math.floor(hi)
            if lo > hi:
                return f"[{show(value['lo'])}, {show(value['hi'])}] holds no integer"
        return lo, hi
    v, pm = value["value"], value["pm"]
    p = _number_problem(v) or (None if is_number(pm) else f"pm: expected a number, got "
                                                          f"{type(pm).__name__} {show(pm)}")
    if p:
        return p if p.startswith("pm") else f"value: {p}"
    p = _number_problem(pm)
    if p:
        return f"pm: {p}"
    if float(pm) < 0:
        return f"pm: {show(pm)} is negative"
    lo_r, hi_r = var.range
    if not lo_r <= v <= hi_r:
        return f"value {show(v)} is outside the range [{lo_r}, {hi_r}]"
    if var.type.kind == "int":
        if not is_integral(v):
            return f"value: expected an integer, got {show(v)}"
        k = math.floor(float(pm))
        return int(v) - k, int(v) + k
    v, pm = float(v), float(pm)
    return sub_down(v, pm), add_up(v, pm)


def box_problem(var, value) -> str | None:
    """Why an interval reading is unusable, or None."""
    got = _parts(var, value)
    if isinstance(got, str):
        return got
    lo, hi = got
    rlo, rhi = var.range
    if hi < rlo or lo > rhi:
        return f"[{show(lo)}, {show(hi)}] lies outside the range [{rlo}, {rhi}]"
    return None


def box(var, value) -> tuple | None:
    """The box of a reading of var: (lo, hi) inside its range (floats for real, ints for
    int), or None when the reading is unusable (checked as state.reading_problem checks)."""
    kind = var.type.kind
    if kind not in ("real", "int"):            # an enum or bool has no box (a dict: a bad reading)
        return None
    rlo, rhi = var.range
    if value.__class__ is dict:
        got = _parts(var, value)
        if isinstance(got, str):
            return None
        lo, hi = got
    else:
        if not is_number(value) or isinstance(value, bool):
            return None
        if kind == "int":
            if not is_integral(value):
                return None
            v = int(value)
            if not rlo <= v <= rhi:
                return None
            u = int(var.uncertainty)
            lo, hi = v - u, v + u
        else:
            if not rlo <= value <= rhi:          # NaN fails too; a huge int before float()
                return None
            v = float(value)
            u = var.uncertainty
            lo, hi = (sub_down(v, u), add_up(v, u)) if u else (v, v)
    if kind == "int":
        lo, hi = max(lo, int(rlo)), min(hi, int(rhi))
    else:
        lo, hi = max(lo, float(rlo)), min(hi, float(rhi))
    return (lo, hi) if lo <= hi else None


def centre(var, value):
    """The central value of a reading: the number itself, `value`, or the box's middle."""
    if value.__class__ is not dict:
        return value
    if "value" in value:
        return value["value"]
    b = box(var, value)
    if b is None:
        return None
    lo, hi = b
    return (lo + hi) // 2 if var.type.kind == "int" else lo / 2 + hi / 2


def half_width(var, value) -> float | int:
    """The half-width of the reading's box around its centre, rounded up (a box of this
    half-width around `centre` contains the reading's box)."""
    if value.__class__ is not dict:
        return int(var.uncertainty) if var.type.kind == "int" else var.uncertainty
    b = box(var, value)
    if b is None:
        return 0
    if "pm" in value:
        return math.floor(float(value["pm"])) if var.type.kind == "int" else float(value["pm"])
    c = centre(var, value)
    lo, hi = b
    if var.type.kind == "int":
        return max(int(c) - lo, hi - int(c))
    c = float(c)
    return max(_up_diff(c, lo), _up_diff(hi, c), 0.0)


def _up_diff(a: float, b: float) -> float:
    """a - b rounded toward +inf."""
    return add_up(a, -b)


def boxes(spec, state: dict) -> dict:
    """{variable: (lo, hi)} for every usable real/int reading whose box has width."""
    out = {}
    for name, var in spec.variables.items():
        if var.type.kind not in ("real", "int"):
            continue
        v = state.get(name)
        if v is None or (v.__class__ is not dict and not var.uncertainty):
            continue
        b = box(var, v)
        if b is not None and b[0] < b[1]:
            out[name] = b
    return out


def uncertain(spec, state: dict) -> bool:
    """Whether some reading of the state stands for a box with width."""
    return bool(boxes(spec, state))


def centres(spec, state: dict) -> dict:
    """The state with every interval reading replaced by its central value."""
    if not any(v.__class__ is dict for v in state.values()):
        return state
    return {k: centre(spec.variables[k], v)
            if v.__class__ is dict and k in spec.variables and _usable(spec.variables[k], v) else v
            for k, v in state.items()}


def _usable(var, value) -> bool:
    return var.type.kind in ("real", "int") and box_problem(var, value) is None


def pm_text(var, value) -> str:
    """'1.6 plus or minus 0.2' for a reading (its centre and half-width)."""
    c = centre(var, value)
    w = half_width(var, value)
    return f"{_g(c)} plus or minus {_g(w)}"


def _g(x) -> str:
    return f"{x:.4g}" if isinstance(x, float) else str(x)


__all__ = ["box", "box_problem", "boxes", "centre", "centres", "half_width", "is_box",
           "uncertain", "sub_down", "add_up", "FORMS"]
