"""Interval enclosures of numeric nodes over the declared ranges (outward-rounded float64).

An enclosure contains both the exact value and the float64 value the runtime computes, at
every state of the domain. The lowering uses it to see where an operation may overflow
(only there do the runtime and the solvers need a finiteness guard), and to reject integer
arithmetic that would leave the exactly representable range."""
from __future__ import annotations

import math

from ..walk import Walker

INF = math.inf
MAXF = 1.7976931348623157e308
FULL = (-INF, INF)


def down(x: float) -> float:
    return x if x == -INF or x != x else math.nextafter(x, -INF)


def up(x: float) -> float:
    return x if x == INF or x != x else math.nextafter(x, INF)


def _clean(lo: float, hi: float) -> tuple[float, float]:
    if lo != lo or hi != hi:
        return FULL
    return lo, hi


def _products(a, b):
    out = []
    for x in a:
        for y in b:
            p = x * y
            out.append(0.0 if p != p else p)     # inf * 0 at a corner: 0 is the limit value
    return out


class Intervals(Walker):
    """node -> (lo, hi) floats, or None for a non-numeric node. `ranges` gives each numeric
    variable's (lo, hi); a variable missing there (e.g. an auxiliary) is unbounded."""
    name = "intervals"

    def __init__(self, ranges: dict[str, tuple[float, float]], params: dict[str, object] | None = None,
                 sizes: dict[str, int] | None = None):
        super().__init__()
        self.ranges, self.params = ranges, params or {}
        self.sizes = sizes or {}              # collection -> most members (count, sum)

    def walk_const(self, n):
        if not n.type.numeric:
            return None
        v = float(n.value) if abs(n.value) < 2 ** 1023 else math.copysign(INF, n.value)
        return (down(v), up(v)) if n.type.kind == "int" and abs(n.value) > 2 ** 53 else (v, v)

    def walk_var(self, n):
        if not n.type.numeric:
            return None
        r = self.ranges.get(n.value)
        return (float(r[0]), float(r[1])) if r is not None else FULL

    def walk_field(self, n):
        """A member field: its declared range, keyed `collection.field`."""
        if not n.type.numeric:
            return None
        r = self.ranges.get(f"{n.value[1]}.{n.value[2]}")
        return (float(r[0]), float(r[1])) if r is not None else FULL

    def walk_count(self, n, a):
        return (0.0, float(self.sizes.get(n.value[1], INF)))

    def walk_sum(self, n, a):
        k = float(self.sizes.get(n.value[1], INF))
        p = _products(a, (0.0, k))
        return _clean(down(min(p)), up(max(p)))

    def walk_qmin(self, n, a):
        """The members' part: with no members the value is +inf (-inf for qmax) by
        definition, never by overflow, and only comparisons ever read it (ir/parse.py)."""
        return a

    walk_qmax = walk_qmin

    def walk_param(self, n):
        if not n.type.numeric:
            return None
        v = float(self.params[n.value]) if n.value in self.params else None
        return (v, v) if v is not None else FULL

    def walk_aux(self, n):
        return FULL if n.type.numeric else None

    def walk_add(self, n, a, b):
        return _clean(down(a[0] + b[0]), up(a[1] + b[1]))

    def walk_sub(self, n, a, b):
        return _clean(down(a[0] - b[1]), up(a[1] - b[0]))

    def walk_mul(self, n, a, b):
        if n.args[0] is n.args[1]:                       # a square
            lo2, hi2 = a[0] * a[0], a[1] * a[1]
            lo = 0.0 if a[0] <= 0 <= a[1] else min(lo2, hi2)
            return _clean(down(lo) if lo > 0 else 0.0, up(max(lo2, hi2)))
        p = _products(a, b)
        return _clean(down(min(p)), up(max(p)))

    def walk_div(self, n, a, b):
        if b[0] <= 0 <= b[1]:
            return FULL
        q = [x / y for x in a for y in b]
        q = [0.0 if x != x else x for x in q]
        return _clean(down(min(q)), up(max(q)))

    def walk_to_real(self, n, a):
        return a

    def walk_neg(self, n, a):
        return (-a[1], -a[0])

    def walk_abs(self, n, a):
        if a[0] >= 0:
            return a
        if a[1] <= 0:
            return (-a[1], -a[0])
        return (0.0, max(-a[0], a[1]))

    def walk_sqrt(self, n, a):
        lo, hi = max(a[0], 0.0), max(a[1], 0.0)
        return (down(math.sqrt(lo)) if lo > 0 else 0.0, up(math.sqrt(hi)) if hi < INF else INF)

    def walk_pow(self, n, a):
        k, out = n.value, (1.0, 1.0)
        for _ in range(k):                               # (pow is expanded before lowering)
            p = _products(out, a)
            out = _clean(down(min(p)), up(max(p)))
        if k % 2 == 0 and out[0] < 0:
            out = (0.0, out[1])
        return out

    def walk_min(self, n, *a):
        return (min(x[0] for x in a), min(x[1] for x in a))

    def walk_max(self, n, *a):
        return (max(x[0] for x in a), max(x[1] for x in a))

    def walk_strict(self, n, a):
        return (min(a[0], -5e-324), a[1])

    def walk_ite(self, n, c, a, b):
        if a is None:
            return None
        return (min(a[0], b[0]), max(a[1], b[1]))

    def _bool(self, n, *a):
        return None

    def walk_guard(self, n, c, a):
        return a

    def walk_rate(self, n, a):
        return FULL

    walk_held_for = walk_within = walk_earlier = _bool

    walk_lt = walk_le = walk_gt = walk_ge = walk_eq = walk_ne = _bool
    walk_and = walk_or = walk_not = walk_implies = walk_finite = _bool
    walk_all = walk_any = _bool


def may_overflow(iv: tuple[float, float] | None) -> bool:
    """Whether a value in this enclosure may fail to be a finite float64."""
    return iv is not None and not (-MAXF <= iv[0] and iv[1] <= MAXF)
