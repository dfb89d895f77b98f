"""Outward rounding: turn a solver's exact answer into short decimals that still satisfy
every requirement, exactly as printed.

Each changed number is rounded away from its original value (further along the move),
to as few decimals as keep the cost within the allowed slack; the printed state is then
re-checked by the runtime evaluator (float64, as the controller computes) and by z3 on
the exact values of those floats. A state that fails either check is never returned."""
from __future__ import annotations

import math
from fractions import Fraction

import z3

DIGITS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 12, 14, 16)


def round_away(x: Fraction, x0: Fraction, digits: int, lo: float, hi: float) -> float:
    """x rounded to `digits` decimals away from x0, kept inside [lo, hi]."""
    q = Fraction(1, 10 ** digits)
    if x > x0:
        r = math.ceil(x / q) * q
    elif x < x0:
        r = math.floor(x / q) * q
    else:
        return float(x0)
    r = min(max(r, Fraction(lo)), Fraction(hi))
    return float(r)


def candidates(exact: dict, original: dict, spec):
    """Printable versions of an exact assignment, shortest decimals first."""
    seen = set()
    for digits in DIGITS:
        out = {}
        for v, x in exact.items():
            var = spec.variables[v]
            if var.type.kind == "real":
                lo, hi = var.range
                out[v] = round_away(Fraction(x), Fraction(original[v]), digits, lo, hi)
            elif var.type.kind == "int":
                out[v] = int(x)
            else:
                out[v] = x
        key = tuple(sorted(out.items(), key=lambda kv: kv[0]))
        if key not in seen:
            seen.add(key)
            yield out
    yield {v: (float(x) if spec.variables[v].type.kind == "real" else x) for v, x in exact.items()}


def verified(ctx, state: dict, requirements) -> bool:
    """Every requirement holds in `state`: runtime margins >= 0 and z3 on the exact floats."""
    m = ctx.env.margins(state)
    if not all(m[c] >= 0 for c in requirements):
        return False
    s = ctx.verifier
    s.push()
    try:
        s.add(*ctx.pin(state, ctx.reads(requirements)))
        s.set("timeout", 2000)
        return s.check(*(ctx.req[c] for c in requirements)) == z3.sat
    finally:
        s.pop()


def printable(ctx, state: dict, exact: dict, requirements, cost, limit) -> tuple[dict, Fraction] | None:
    """The shortest outward-rounded state whose cost stays <= limit and which re-checks."""
    for vals in candidates(exact, state, ctx.spec):
        c = cost(vals)
        if c > limit:
            continue
        full = dict(state)
        full.update(vals)
        if verified(ctx, full, requirements):
            return full, c
    return None
