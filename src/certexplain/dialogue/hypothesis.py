"""Hypothetical states S'_t: the steps of a what-if applied to a recorded state.

An action moves a point (the worker) away from or toward another (the robot) by an
amount, or sets variables; an assignment sets a variable (or a distance, by moving the
point along its bearing); naming an entity as gone clears its facts. The certified
parameters P are never touched."""
from __future__ import annotations

import math

from ..errors import QueryError
from .lexicon import Lexicon
from .understand import Step


class Ambiguous(QueryError):
    """A name that could mean several variables; the answer asks which."""

    def __init__(self, word: str, options: tuple[str, ...]):
        self.options = options
        super().__init__(f"which {word} do you mean: {' or '.join(options)}?")


def apply_steps(lex: Lexicon, state: dict, steps: list[Step], entities=()) -> dict:
    """The changes {var: new value} that the steps make to `state`, in order. A clear step
    with no facts ("it leaves") clears the entities last talked about."""
    spec = lex.env.spec
    cur = dict(state)
    for s in steps:
        if s.clear is not None:
            facts = s.clear or {k: v for e in entities for k, v in lex.entities[e].facts.items()
                                if "none" in getattr(spec.variables[k].type, "values", ())}
            if not facts:
                raise QueryError("what should be gone? Name it, e.g. \"what if the "
                                 + next((e.name.removeprefix("the ") for e in lex.entities.values() if e.words), "...")
                                 + " leaves?\"")
            for v in facts:
                cur[v] = "none"
        elif s.action is not None:
            a = lex.actions[s.action]
            cur.update(a.set)
            if a.move is not None:
                amount = a.amount if s.amount is None else s.amount
                _radial(spec, cur, a.move, a.anchor, delta=a.sign * amount)
        elif s.var == "distance":
            mover = next(a for a in lex.actions.values() if a.move is not None)
            _radial(spec, cur, mover.move, mover.anchor, to=s.value)
        elif s.var is not None:
            var = _choose(lex, s)
            if var in spec.defines:
                mover = next((a for a in lex.actions.values() if a.move is not None), None)
                if mover is None:
                    raise QueryError(f"{var} is computed from other readings; name the readings to change")
                _radial(spec, cur, mover.move, mover.anchor, to=float(s.value))
            else:
                cur[var] = _typed(spec.variables[var], s.value)
    return {k: v for k, v in cur.items() if state.get(k) != v or k not in state}


def _choose(lex: Lexicon, s: Step) -> str:
    opts = s.options or (s.var,)
    if len(opts) == 1:
        return opts[0]
    act = [v for v in opts if lex.env.spec.variables[v].actionable]
    if len(act) == 1:
        return act[0]
    raise Ambiguous(s.var.split(".")[-1], opts)


def _typed(var, value):
    kind = var.type.kind
    if kind == "real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise QueryError(f"{var.name} is a number, not {value!r}")
        if var.range and var.range[1] <= 1.0 and value > 1.0 and value <= 100:
            value = value / 100.0                        # "visibility 70" read as 70 %
        return float(value)
    if kind == "int":
        return int(round(value))
    if kind == "bool":
        return bool(value)
    if value not in var.type.values:
        raise QueryError(f"{var.name} is one of {', '.join(var.type.values)}, not {value!r}")
    return value


def _radial(spec, cur: dict, point, anchor, delta: float | None = None, to: float | None = None) -> None:
    """Move `point` along the line from `anchor`: by `delta` metres, or to distance `to`."""
    (px, py), (ax, ay) = point, anchor
    dx, dy = cur[px] - cur[ax], cur[py] - cur[ay]
    d = math.hypot(dx, dy)
    ux, uy = (dx / d, dy / d) if d > 1e-9 else (1.0, 0.0)
    new = max(0.0, d + delta) if to is None else max(0.0, to)
    x, y = cur[ax] + ux * new, cur[ay] + uy * new
    for name, v in ((px, x), (py, y)):
        lo, hi = spec.variables[name].range
        if not lo <= v <= hi:
            raise QueryError(f"that would put {name} at {v:.2f}, outside its range [{lo}, {hi}]")
    cur[px], cur[py] = round(x, 6), round(y, 6)
