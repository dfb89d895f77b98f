"""What-if: form the hypothetical state S' from the given assignments (P stays certified and
cannot be assigned), decide in S', and for a target say whether it is permitted there and,
if not, the counterfactual from S'."""
from __future__ import annotations

import re

from ..errors import QueryError
from ..state import reading_problem
from .answers import WhatIfAnswer
from .counterfactual import counterfactual

_ASSIGN = re.compile(r"^\s*([A-Za-z_][\w.]*(?:\[[^\]=]*\][\w.]*)*)\s*(\+=|-=|=)\s*(.*?)\s*$")
_TRUE, _FALSE = {"true", "yes", "1", "on"}, {"false", "no", "0", "off"}


def _check_name(env, name: str) -> None:
    if name.startswith("P.") or name in {f"P.{p}" for p in env.spec.parameters}:
        raise QueryError(f"{name} is a certified parameter of {env.id}: what-if never changes P "
                         "(the envelope is certified); change a state variable instead")
    if name not in env.spec.variables:
        raise QueryError(f"{name!r} is not a variable of {env.id} "
                         f"(variables: {', '.join(env.spec.variables)})")


def parse_value(env, name: str, text: str):
    """A command-line value for variable `name`, typed by its declaration."""
    var = env.spec.variables[name]
    kind = var.type.kind
    t = text.strip().strip("'\"")
    try:
        if kind == "real":
            return float(t)
        if kind == "int":
            return int(t)
    except ValueError:
        raise QueryError(f"{name} is {kind}: {text!r} is not a number") from None
    if kind == "bool":
        if t.lower() in _TRUE:
            return True
        if t.lower() in _FALSE:
            return False
        raise QueryError(f"{name} is bool: {text!r} is not true/false")
    if t not in var.type.values:
        raise QueryError(f"{name}: {text!r} is not one of {', '.join(var.type.values)}")
    return t


def parse_assignment(env, text: str) -> tuple[str, str, object]:
    """'human.x=3' / 'human.x+=1' / 'human.x-=0.5' -> (name, op, value)."""
    m = _ASSIGN.match(text)
    if not m:
        raise QueryError(f"cannot read the assignment {text!r} (write VAR=VALUE, VAR+=D or VAR-=D)")
    name, op, raw = m.groups()
    _check_name(env, name)
    if op != "=" and not env.spec.variables[name].type.numeric:
        raise QueryError(f"{name} is {env.spec.variables[name].type.kind}: only numbers take {op}")
    return name, op, parse_value(env, name, raw)


def apply_changes(env, state: dict, changes) -> tuple[dict, dict]:
    """S' and {var: {from, to}} from a dict of values or a list of assignment strings."""
    if isinstance(changes, dict):
        items = []
        for name, value in changes.items():
            _check_name(env, name)
            items.append((name, "=", value))
    else:
        items = [parse_assignment(env, c) if isinstance(c, str) else c for c in changes]
    new = dict(state)
    for name, op, value in items:
        if op != "=":
            old = new.get(name)
            if reading_problem(env.spec.variables[name], old):
                raise QueryError(f"{name} has no usable reading ({old!r}) to change by {op}{value}")
            value = old + value if op == "+=" else old - value
            if env.spec.variables[name].type.kind == "real":
                value = float(value)
        problem = reading_problem(env.spec.variables[name], value)
        if problem:
            raise QueryError(f"what-if {name}: {problem}")
        new[name] = value
    diff = {n: {"from": state.get(n), "to": new[n]} for n, _, _ in items if state.get(n) != new[n]}
    return new, diff


def what_if(env, state: dict, changes, target: str | None = None, *, request: str | None = None,
            **options) -> WhatIfAnswer:
    """Decide in S' = state with `changes` (same P); with a target, reach it from S'."""
    if env.spec.collections and env.spec.layout is None:      # member fields by key
        from ..members import what_if as on_members
        return on_members(env, state, changes, target, request=request, **options)
    state = env.state(state)
    if target is not None:
        env.check_behaviour(target, "target")
    if request is not None:
        env.check_behaviour(request, "request")
    before = env.decide(state, request=request).behaviour
    new, diff = apply_changes(env, state, changes)
    d = env.decide(new, request=request)
    permitted, cf = judge(env, d, target, lambda: counterfactual(env, new, target, **options))
    text = _text(diff, before, d, target, permitted, cf)
    return WhatIfAnswer(diff, before, d, target, permitted, cf, text)


def judge(env, d, target: str | None, reach) -> tuple[bool | None, object]:
    """(is `target` permitted by the decision `d` in S', the counterfactual from S' if not).

    One judge: the controller's decision in S' (over the boxes of the readings where it
    decides over boxes); `reach()` computes the counterfactual, which is robust in the
    same cases, so an answer never says both "still not permitted" and "already
    permitted"."""
    if target is None:
        return None, None
    permitted = all(d.margins[c] >= 0 for c in env.spec.behaviours[target].requires)
    if permitted:
        return True, None
    return False, reach()


def _text(diff, before, d, target, permitted, cf) -> str:
    what = ", ".join(f"{v} = {c['to']}" for v, c in diff.items()) or "nothing changed"
    if d.behaviour == before:
        text = f"If {what}, the decision would still be {d.behaviour}"
    else:
        text = f"If {what}, the decision would be {d.behaviour} instead of {before}"
    if d.binding:
        text += f" (blocked: {', '.join(d.binding)})"
    text += " - under the same certified parameters P."
    if target is not None:
        if permitted:
            text += f" {target} would be permitted."
        else:
            text += f" {target} would still not be permitted. " + (cf.text if cf else "")
    return text
