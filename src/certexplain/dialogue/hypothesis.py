"""Hypothetical states S'_t: the steps of a what-if applied to a recorded state.

An action moves a point (the worker) away from or toward another (the robot) by an
amount, or sets variables; an assignment sets a variable (or a distance, by moving the
point along its bearing); naming an entity as gone clears its facts. The certified
parameters P are never touched."""
from __future__ import annotations

import math

from ..errors import QueryError
from ..state import reading_problem
from .grammar import num
from .lexicon import Lexicon
from .steps import Step


class Ambiguous(QueryError):
    """A name that could mean several variables; the answer asks which."""

    def __init__(self, word: str, options: tuple[str, ...]):
        self.word, self.options = word, options
        super().__init__(f"which {word} do you mean: {' or '.join(options)}?")


class Refused(QueryError):
    """A what-if that is not answered by guessing: a value outside a variable's declared
    range, a fraction for an integer, a certified parameter, or a position computed from an
    unusable reading. `kind` is range | integer | parameter | reading | entity | value | number;
    `info` the details."""

    def __init__(self, message: str, kind: str, **info):
        self.kind, self.info = kind, info
        super().__init__(message)


def apply_steps(lex: Lexicon, state: dict, steps: list[Step], entities=()) -> dict:
    """The changes {var: new value} that the steps make to `state`, in order. A clear step
    with no facts ("it leaves") clears the entities last talked about."""
    spec = lex.env.spec
    cur = dict(state)
    for s in steps:
        if s.params:
            raise refuse_parameters(spec, s.params, s)
        if s.clear is not None:
            facts = s.clear or (dict(lex.entities[entities[0]].facts) if entities else {})   # "it": the first
            if not facts:
                raise QueryError("what should be gone? Name it, for example \"what if the "
                                 + next((e.name.removeprefix("the ") for e in lex.entities.values() if e.words), "...")
                                 + " leaves?\"")
            for v, value in facts.items():
                cur[v] = _without(lex, v, value)
        elif s.facts is not None:
            cur.update(s.facts)
        elif s.action is not None:
            a = lex.actions[s.action]
            cur.update(a.set)
            if a.move is not None:
                amount = a.amount if s.amount is None else _number("the amount", s.amount)
                _radial(spec, cur, a.move, a.anchor, delta=a.sign * amount)
        elif s.var == "distance":
            mover = next(a for a in lex.actions.values() if a.move is not None)
            _radial(spec, cur, mover.move, mover.anchor, to=_distance("the distance", _relative(
                s, _gap(spec, cur, mover), "the distance")))
        elif s.var is not None:
            var = _choose(lex, s)
            if var in spec.defines:
                mover = next((a for a in lex.actions.values() if a.move is not None), None)
                if mover is None:
                    raise QueryError(f"{var} is computed from other readings; name the readings to change")
                _radial(spec, cur, mover.move, mover.anchor, to=_distance(var, _relative(s, _gap(spec, cur, mover), var)))
            else:
                now = cur.get(var)
                if (s.scale is not None or s.delta is not None) and reading_problem(spec.variables[var], now):
                    raise Refused(f"I can't work out a change relative to {var}: its reading is unusable "
                                  f"({reading_problem(spec.variables[var], now)}).", "reading",
                                  readings=[{"variable": var, "problem": reading_problem(spec.variables[var], now)}])
                cur[var] = _typed(spec.variables[var], _relative(s, now, var), s.unit if s.scale is None and
                                  s.delta is None else None)
    return {k: v for k, v in cur.items() if state.get(k) != v or k not in state
            or isinstance(v, bool) != isinstance(state.get(k), bool)}


def _relative(s: Step, now, name: str):
    """The value a step gives: said outright, or relative to the reading now ("twice as far",
    "0.1 higher")."""
    if s.scale is None and s.delta is None:
        return s.value
    if isinstance(now, bool) or not isinstance(now, (int, float)):
        raise Refused(f"I can't work out a change relative to {name}: it is not a number now.",
                      "value", variable=name, value=now)
    v = float(now) * s.scale if s.scale is not None else float(now) + s.delta
    return round(v, 9)


def _gap(spec, cur: dict, mover) -> float | None:
    """The distance between the point a move action moves and its anchor, now (None when a
    reading it needs is unusable: _radial refuses then)."""
    (px, py), (ax, ay) = mover.move, mover.anchor
    vals = [cur.get(v) if isinstance(v, str) else v for v in (px, py, ax, ay)]
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in vals):
        bad = [{"variable": v, "problem": reading_problem(spec.variables[v], cur.get(v)) or "unusable"}
               for v in (px, py, ax, ay) if isinstance(v, str) and reading_problem(spec.variables[v], cur.get(v))]
        raise Refused("I can't work out where that would put you: "
                      + "; ".join(f"{b['variable']} is unusable ({b['problem']})" for b in bad)
                      + ". I never guess a position: with an unusable reading I fail safe and treat "
                        "every check that reads it as failed.", "reading", readings=bad)
    return math.hypot(vals[0] - vals[2], vals[1] - vals[3])


def _without(lex: Lexicon, v: str, value):
    """The reading of `v` once the entity with fact v = value is gone: "none" for an enum
    that has it, the other value of a two-valued enum, the negation of a bool; anything else
    is refused (nothing is guessed)."""
    var = lex.env.spec.variables[v]
    kind = var.type.kind
    if kind == "bool":
        return not value
    if kind == "enum" and "none" in var.type.values:
        return "none"
    if kind == "enum" and len(var.type.values) == 2:
        return next(x for x in var.type.values if x != value)
    others = ", ".join(x for x in var.type.values if x != value) if kind == "enum" else "a number"
    raise Refused(f"I can't tell what {v} would be instead of {_g(value)}: say which ({others}).",
                  "entity", variable=v, value=value)


def _choose(lex: Lexicon, s: Step) -> str:
    opts = s.options or (s.var,)
    if len(opts) == 1:
        return opts[0]
    act = [v for v in opts if lex.env.spec.variables[v].actionable]
    if len(act) == 1:
        return act[0]
    raise Ambiguous(s.var.split(".")[-1], opts)


def refuse_parameters(spec, params: tuple[str, ...], s: Step | None = None) -> Refused:
    """P is certified: a what-if that would change it is refused, naming the parameters."""
    s = s or Step()
    names = [f"P.{p}" for p in params]
    listed = "; ".join(f"P.{p} = {_g(spec.parameters[p].value)}"
                       + (f" {spec.parameters[p].unit}" if getattr(spec.parameters[p], "unit", None) else "")
                       + (f" - {spec.parameters[p].doc}" if spec.parameters[p].doc else "")
                       for p in params)
    one = len(names) == 1
    msg = (f"I can't answer that what-if: {'that is' if one else 'those are'} the certified "
           f"parameter{'' if one else 's'} {', '.join(names)} ({listed}), and a what-if never changes P.")
    if s.var in spec.defines and isinstance(s.value, (int, float)) and not isinstance(s.value, bool):
        msg += f" I can tell you what would happen if the reading changed, e.g. \"what if I were {s.value:g} m away?\""
    return Refused(msg, "parameter", parameters=names,
                   value=s.value if isinstance(s.value, (int, float)) else None,
                   suggest=s.var in spec.defines)


def _g(v) -> str:
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return num(float(v)) if abs(v) < 1e6 else f"{v:g}"
    return str(v).lower()


def _number(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        raise Refused(f"{name} is a number, not {value!r}", "range", variable=name, value=value)
    if not math.isfinite(value):
        raise Refused("I can't answer that what-if: that number is too large to work with (it overflows "
                      "to infinity), and I don't guess what you meant.", "number", variable=name, value=None)
    return float(value)


def _distance(name: str, value) -> float:
    v = _number(name, value)
    if v < 0:
        raise Refused(f"a distance can't be negative ({v:g}); I don't guess what you meant",
                      "range", variable=name, value=v)
    return v


def _typed(var, value, unit: str | None = None):
    """The value as the variable's type; anything outside its declared range, or a fraction
    for an integer, is refused rather than rescaled or rounded."""
    kind = var.type.kind
    if kind in ("real", "int"):
        value = _number(var.name, value)
        if unit == "%" and var.range and var.range[1] > 1.0:
            value *= 100.0                               # "70 %" of a 0..100 reading
        lo, hi = var.range
        if not lo <= value <= hi:
            raise Refused(f"I can't answer that what-if: {var.name} = {_g(value)} is outside its declared "
                          f"range [{lo:g}, {hi:g}]" + (" (for a percentage, write %, e.g. 70 %)" if hi <= 1.0 < value <= 100
                                                        and unit != "%" else "") + ".",
                          "range", variable=var.name, value=value, range=[lo, hi])
        if kind == "int":
            if value != int(value):
                raise Refused(f"I can't answer that what-if: {var.name} is a whole number, not {_g(value)}.",
                              "integer", variable=var.name, value=value)
            return int(value)
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise Refused(f"I can't answer that what-if: {var.name} is yes or no, not {_g(value)}.",
                          "value", variable=var.name, value=value)
        return value
    if value not in var.type.values:
        raise Refused(f"I can't answer that what-if: {var.name} is one of {', '.join(var.type.values)}, "
                      f"not {_g(value)}.", "value", variable=var.name, value=value)
    return value


def _radial(spec, cur: dict, point, anchor, delta: float | None = None, to: float | None = None) -> None:
    """Move `point` along the line from `anchor` (variables or a fixed point): by `delta`
    metres, or to distance `to`."""
    (px, py), (ax, ay) = point, anchor
    bad = [{"variable": v, "problem": p} for v in (px, py, ax, ay) if isinstance(v, str)
           for p in [reading_problem(spec.variables[v], cur.get(v))] if p]
    if bad:                                      # never guess a position from a bad reading
        raise Refused("I can't work out where that would put you: "
                      + "; ".join(f"{b['variable']} is unusable ({b['problem']})" for b in bad)
                      + ". I never guess a position: with an unusable reading I fail safe and treat "
                        "every check that reads it as failed.", "reading", readings=bad)
    axv, ayv = (cur[a] if isinstance(a, str) else a for a in (ax, ay))
    dx, dy = cur[px] - axv, cur[py] - ayv
    d = math.hypot(dx, dy)
    ux, uy = (dx / d, dy / d) if d > 1e-9 else (1.0, 0.0)
    new = max(0.0, d + delta) if to is None else max(0.0, to)
    x, y = axv + ux * new, ayv + uy * new
    for name, v in ((px, x), (py, y)):
        lo, hi = spec.variables[name].range
        if not lo <= v <= hi:
            raise Refused(f"I can't answer that what-if: it would put {name} at {_g(v)}, outside its "
                          f"declared range [{lo:g}, {hi:g}].", "range", variable=name,
                          value=round(v, 2) if abs(v) < 1e6 else v, range=[lo, hi], moved=True)
    cur[px], cur[py] = round(x, 6), round(y, 6)
