"""Printable states: turn a solver's exact answer into short decimals that still satisfy
every requirement, exactly as printed.

Candidates round each changed number to few decimals — away from its original value,
or towards it, each variable its own way when there are few (a vertex optimum sits on
two boundaries at once) — and keep every unchanged variable at its exact value. A
candidate is accepted only if its cost stays within the allowed slack and it re-checks:
the runtime evaluator (float64, as the controller computes) and exact arithmetic on the
printed floats (backends.exact; z3 only when a square root is too close to call)."""
from __future__ import annotations

import itertools
import math
from fractions import Fraction

import z3

from ..backends.exact import holds_exactly

DIGITS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 12, 14, 16)
MAX_DIRECTIONS = 4                        # per-variable directions tried for up to 4 numbers


def round_to(x: Fraction, x0: Fraction, digits: int, lo: float, hi: float, mode: int) -> float:
    """x rounded to `digits` decimals: mode 1 away from x0, -1 towards it, 0 nearest;
    kept inside [lo, hi]."""
    q = Fraction(1, 10 ** digits)
    if x == x0:
        return float(x0)
    up = x > x0
    if mode == 0:
        r = round(x / q) * q
    elif (mode == 1) == up:
        r = math.ceil(x / q) * q
    else:
        r = math.floor(x / q) * q
    r = min(max(Fraction(r), Fraction(lo)), Fraction(hi))
    return float(r)


def candidates(exact: dict, original: dict, spec, numeric: list[str]):
    """Printable versions of an exact assignment, shortest decimals first."""
    moved = [v for v in numeric if Fraction(exact[v]) != Fraction(original[v])]
    if len(moved) <= MAX_DIRECTIONS:
        directions = list(itertools.product((1, -1), repeat=len(moved))) + [(0,) * len(moved)]
    else:
        directions = [(1,) * len(moved), (0,) * len(moved), (-1,) * len(moved)]
    seen = set()
    for digits in DIGITS:
        for dirs in directions:
            out = dict(exact)
            for v, mode in zip(moved, dirs):
                var = spec.variables[v]
                lo, hi = var.range
                r = round_to(Fraction(exact[v]), Fraction(original[v]), digits if var.type.kind
                             == "real" else 0, lo, hi, mode)
                out[v] = int(r) if var.type.kind == "int" else r
            for v in numeric:
                if v not in moved:
                    out[v] = original[v]
            key = tuple(sorted((k, repr(x)) for k, x in out.items()))
            if key not in seen:
                seen.add(key)
                yield out
    yield {v: (float(x) if spec.variables[v].type.kind == "real" else
               int(x) if spec.variables[v].type.kind == "int" else x) for v, x in exact.items()}


def verified(env, state: dict, requirements) -> bool:
    """Every requirement holds in `state`: runtime margins >= 0, and exactly on the values
    of those floats."""
    m = env.margins(state)
    if not all(m[c] >= 0 for c in requirements):
        return False
    low = env.lowering("exact")
    for c in requirements:
        r = holds_exactly(low.holds(c), state)
        if r is None:
            r = _z3_holds(env, state, c)
        if not r:
            return False
    return True


def _z3_holds(env, state: dict, cid: str) -> bool:
    from ..solve import Session, Deadline
    enc = env.encoding("exact")
    s = Session(enc, Deadline(5.0))
    s.add(*enc.pin(state, env.spec.constraints[cid].variables))
    return s.check(z3.Not(s.use(enc.holds(cid)))) == "unsat"


def printable(prob, values: dict, limit, *, count: int | None = None) -> tuple[dict, Fraction] | None:
    """The shortest rounded full state whose cost stays <= limit (and, for l0, changes at
    most `count` variables) and which re-checks."""
    for vals in candidates(values, prob.state, prob.spec, prob.numeric):
        c = prob.cost_of(vals)
        if c > limit:
            continue
        if count is not None and prob.count_of(vals) > count:
            continue
        full = prob.full(vals)
        if verified(prob.env, full, prob.requirements):
            return full, c
    return None
