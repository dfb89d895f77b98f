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


def round_away(x: Fraction, x0: Fraction, digits: int, lo: float, hi: float, further: int = 0) -> float:
    """x rounded to `digits` decimals away from x0 (and `further` steps of 10^-digits on;
    further=-1: to the nearest), kept inside [lo, hi]."""
    q = Fraction(1, 10 ** digits)
    if further < 0:
        r = round(x / q) * q
    elif x > x0:
        r = (math.ceil(x / q) + further) * q
    elif x < x0:
        r = (math.floor(x / q) - further) * q
    else:
        return float(x0)
    r = min(max(Fraction(r), Fraction(lo)), Fraction(hi))
    return float(r)


def candidates(exact: dict, original: dict, spec, snap=None):
    """Printable versions of an exact assignment, shortest decimals first. With `snap`, a
    variant that keeps every number moved by at most `snap` (weighted) at its original
    value comes first at each length: solvers leave such dust, people should not see it."""
    seen = set()
    dust = set()
    if snap is not None:
        for v, x in exact.items():
            var = spec.variables[v]
            if var.type.numeric and Fraction(x) != Fraction(original[v]) and \
                    Fraction(var.cost) * abs(Fraction(x) - Fraction(original[v])) <= snap:
                dust.add(v)
    variants = [(k, f) for f in (0, -1, 1) for k in ([dust, set()] if dust else [set()])]
    for digits, (keep, further) in ((d, k) for d in DIGITS for k in variants):
        out = {}
        for v, x in exact.items():
            if v in keep:
                out[v] = original[v]
                continue
            var = spec.variables[v]
            if var.type.kind == "real":
                lo, hi = var.range
                out[v] = round_away(Fraction(x), Fraction(original[v]), digits, lo, hi, further)
            elif var.type.kind == "int":
                lo, hi = var.range
                out[v] = int(round_away(Fraction(x), Fraction(original[v]), 0, lo, hi, further))
            else:
                out[v] = x
        key = tuple(sorted(out.items(), key=lambda kv: kv[0]))
        if key not in seen:
            seen.add(key)
            yield out
    yield {v: (float(x) if spec.variables[v].type.kind == "real" else
               int(x) if spec.variables[v].type.kind == "int" else x) for v, x in exact.items()}


def verified(ctx, state: dict, requirements, exact: bool = True) -> bool:
    """Every requirement holds in `state`: runtime margins >= 0 and (with `exact`) z3 on the
    exact values of the floats. z3 gets the requirements with every variable substituted,
    in a fresh solver: for a closed formula that is several times faster than pinning
    variables in the shared incremental solver (measured: 2 ms against 12 ms with sqrt)."""
    m = ctx.env.margins(state)
    if not all(m[c] >= 0 for c in requirements):
        return False
    if not exact:
        return True
    enc = ctx.enc
    sub = [(enc.vars[v], enc.value(v, state[v])) for v in ctx.reads(requirements)]
    s = z3.Solver()
    s.set("timeout", 5000)
    s.add(z3.substitute(z3.And(*[ctx.holds[c] for c in requirements]), *sub))
    s.add(*(z3.substitute(a, *sub) for a in enc.axioms))
    return s.check() == z3.sat


def printable(ctx, state: dict, values: dict, requirements, cost, limit,
              snap: bool = False, exact: bool = True) -> tuple[dict, Fraction] | None:
    """The shortest outward-rounded state whose cost stays <= limit and which re-checks
    (by z3 too unless exact=False: callers that re-check the final answer skip it)."""
    dust = None
    if snap and limit != math.inf:
        dust = max(limit - cost(values), Fraction(0)) + Fraction(1, 10 ** 9)
    for vals in candidates(values, state, ctx.spec, dust):
        c = cost(vals)
        if c > limit:
            continue
        full = dict(state)
        full.update(vals)
        if verified(ctx, full, requirements, exact):
            return full, c
    return None
