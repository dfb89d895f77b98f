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
from fractions import Fraction

import z3

from ..backends.exact import holds_exactly

DIGITS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 12, 14, 16)
MAX_DIRECTIONS = 4                        # per-variable directions tried for up to 4 numbers


def round_to(x: Fraction, x0: Fraction, digits: int, lo: float, hi: float, mode: int) -> float:
    """x rounded to `digits` decimals: mode 1 away from x0, 2 one step further still,
    -1 towards it, 0 nearest; kept inside [lo, hi]. Integer arithmetic throughout."""
    x, x0 = Fraction(x), Fraction(x0)
    if x == x0:
        return float(x0)
    scale = 10 ** digits
    n, m = x.numerator * scale, x.denominator
    down, up_ = n // m, -(-n // m)                 # floor and ceil of x * 10^digits
    moving_up = x > x0
    if mode == 0:
        k = (2 * n + m) // (2 * m)
    elif mode > 0:                                 # away from x0 (one step more for 2)
        k = (up_ + (mode == 2)) if moving_up else (down - (mode == 2))
    else:                                          # towards x0
        k = down if moving_up else up_
    return min(max(k / scale, lo), hi)


def candidates(exact: dict, original: dict, spec, numeric: list[str], max_digits: int = 16):
    """Printable versions of an exact assignment, shortest decimals first."""
    moved = [v for v in numeric if Fraction(exact[v]) != Fraction(original[v])]
    if len(moved) <= MAX_DIRECTIONS:
        directions = list(itertools.product((1, -1), repeat=len(moved)))
    else:
        directions = [(1,) * len(moved), (-1,) * len(moved)]
    directions += [(0,) * len(moved), (2,) * len(moved)]
    fixed = dict(exact)
    for v in numeric:
        if v not in moved:
            fixed[v] = original[v]
    info = [(v, Fraction(exact[v]), Fraction(original[v]), spec.variables[v]) for v in moved]
    seen = set()
    for digits in (d for d in DIGITS if d <= max_digits):
        cache: dict[tuple[str, int], float] = {}
        for dirs in directions:
            out = dict(fixed)
            for (v, x, x0, var), mode in zip(info, dirs):
                key = (v, mode)
                if key not in cache:
                    lo, hi = var.range
                    r = round_to(x, x0, digits if var.type.kind == "real" else 0, lo, hi, mode)
                    cache[key] = int(r) if var.type.kind == "int" else r
                out[v] = cache[key]
            key = tuple(out[v] for v in moved)
            if key not in seen:
                seen.add(key)
                yield out
    if max_digits >= 16:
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


def printable(prob, values: dict, limit, *, count: int | None = None,
              max_digits: int = 16) -> tuple[dict, Fraction] | None:
    """The shortest rounded full state whose cost stays <= limit (and, for l0, changes at
    most `count` variables) and which re-checks."""
    quick = prob.float_cost
    rough = float(limit) * (1 + 1e-9) + 1e-300 if limit != float("inf") else None
    for vals in candidates(values, prob.state, prob.spec, prob.numeric, max_digits):
        if rough is not None and quick is not None and quick(vals) > rough:
            continue                       # clearly over the limit: no exact arithmetic needed
        full = prob.full(vals)
        m = prob.env.margins(full)
        if not all(m[r] >= 0 for r in prob.requirements):
            continue                       # the controller refuses it: no exact cost needed
        c = prob.cost_of(vals)
        if c > limit:
            continue
        if count is not None and prob.count_of(vals) > count:
            continue
        if verified(prob.env, full, prob.requirements):
            return full, c
    return None
