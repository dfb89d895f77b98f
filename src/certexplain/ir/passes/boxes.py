"""Boxes: the interval IR of an expression whose readings are known only to within a box.

Given the *boxed* variables, each with IR nodes for the two ends of its box, every numeric
node n becomes `Box(lo, hi, ok)`: IR expressions such that lo <= n <= hi at every point of
the box (for the exact value and for the float64 value the runtime computes there), and
`ok`, a condition under which n is defined at every point of the box. Every condition
becomes `Cond(must, may, ok)`: must -> it holds at every point, it holds at some point ->
may. A node that reads no boxed variable is its own bounds (`lo is hi is n`), so it is
computed exactly as the controller computes it at a point.

  a + b  [al + bl, ah + bh]          a - b  [al - bh, ah - bl]        -a  [-ah, -al]
  a * b  the four corner products (one or two where the signs are known; x*x is a square)
  a / b  the corner quotients, ok where b's box excludes 0
  sqrt   [sqrt al, sqrt ah], ok where al >= 0     abs / min / max / strict: monotone
  c ? a : b   the branch c must take, else the hull of both
  guard(c, a) a's bounds, defined where c must hold (undefined elsewhere: fail-safe)
  all / any / count / qmin / qmax over members: the same quantifier of the body's bounds
  (members' fields are points); a real sum over members of boxes has no bound
  a >= b must: al >= bh, may: ah >= bl (and so on for the other comparisons)

`outward=True` (the runtime, float64): each real rounding operation's lower end t is
stepped down past the float64 below it, the upper one up (`Boxes.step`), by one rounded
product that the runtime and numpy compute bit for bit alike: t * (1 - 2**-52) for t >= 0
and t * (1 + 2**-52) for t <= 0 (and the mirror image up). A float64's spacing is at most
|t| * 2**-52, so the exact product lies at or beyond the neighbouring float and rounding
cannot bring it back. Where t's sign is known (`fsign`) the product is written out;
otherwise the `down`/`up` operators choose it at run time (the runtime by the sign, numpy
by copysign). A product, quotient or square root then steps a further 5e-324 (its result
may have underflowed to 0 or a subnormal), a sum does not (`down_sum`/`up_sum`): an exact 0
stays 0 (a float64 sum is 0 only when it is exact, and a subnormal sum is exact), so a box
touching a threshold still holds there. `outward=False` (the solvers, exact reals): no
rounding at all. The sign of a node over the declared ranges (intervals.py) picks the cheap
formula where it is known and clips lower ends at 0 where the node cannot be negative (so a
rounded square never makes a square root undefined)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..nodes import BOOL, FALSE, REAL, TRUE, Node, cmp, conj, const, disj, ite, neg_bool
from ..walk import post_order
from .defined import defined
from .intervals import Intervals, may_overflow

ROUND = frozenset({"down", "up", "down_sum", "up_sum"})
_ZERO = const(0.0)
STEP = 2.0 ** -52                   # a float64's spacing is at most |t| * STEP (or 5e-324)
ETA = 5e-324
_STRUCTURAL = frozenset({"add", "sub", "mul", "div", "neg", "sqrt", "abs", "min", "max", "ite",
                         "to_real"})


@dataclass(frozen=True)
class Box:
    """Bounds of a numeric node over a box of readings."""
    lo: Node
    hi: Node
    ok: Node = TRUE

    @property
    def point(self) -> bool:
        """Its own bounds, defined everywhere it is defined at a point: a Box whose `ok`
        reads the box (a guard, a denominator that may be 0) is not a point, else a parent
        would compute it as the point runtime does, on the raw readings."""
        return self.lo is self.hi and self.ok is TRUE


@dataclass(frozen=True)
class Cond:
    """A condition over a box: `must` -> holds everywhere; holds somewhere -> `may`."""
    must: Node
    may: Node
    ok: Node = TRUE

    @property
    def point(self) -> bool:
        return self.must is self.may and self.ok is TRUE


def _n(op: str, args, t) -> Node:
    return Node(op, tuple(args), None, t)


def _next(v: float, direction: float) -> float:
    return v if v == direction or v != v else math.nextafter(v, direction)


class Boxes:
    """node -> Box / Cond for one set of boxed variables (memoised on nodes).

    `ends`: variable name -> (lo node, hi node); `static`: the Intervals walker of the
    declared ranges (a node's sign over the whole domain); `outward`: round outward."""

    def __init__(self, ends: dict[str, tuple[Node, Node]], static: Intervals, outward: bool):
        self.ends, self.static, self.outward = ends, static, outward
        self.memo: dict[Node, Box | Cond] = {}
        self.ranges = dict(static.ranges)
        for name, (lo, hi) in ends.items():
            for e in (lo, hi):
                if e.op == "var" and name in static.ranges:
                    self.ranges[e.value] = static.ranges[name]
        self.signs: dict[Node, int] = {}
        self.enclosure = BoxIntervals(self.ranges, static.params, static.sizes)

    def __call__(self, root: Node) -> Box | Cond:
        memo = self.memo
        if root in memo:
            return memo[root]
        for n in post_order([root]):
            if n not in memo:
                memo[n] = self._one(n, [memo[a] for a in n.args])
        return memo[root]

    # rounding ----------------------------------------------------------------------------
    def down(self, x: Node, t, total: bool = False) -> Node:
        """x's lower end rounded one step down (`total`: x is a sum: an exact 0 stays)."""
        if not self.outward or t.kind != "real":
            return x
        if x.op == "const":
            return x if total and x.value == 0 else const(_next(x.value, -math.inf))
        return self.step(x, True, total)

    def up(self, x: Node, t, total: bool = False) -> Node:
        if not self.outward or t.kind != "real":
            return x
        if x.op == "const":
            return x if total and x.value == 0 else const(_next(x.value, math.inf))
        return self.step(x, False, total)

    def step(self, x: Node, down: bool, total: bool) -> Node:
        """x (a float64 result, rounded to nearest) moved past its neighbouring float,
        down or up: then the exact value lies on the right side (a float sum's error is
        at most half a spacing, and an inexact sum is a normal number, so `total` needs no
        5e-324; other results may have underflowed)."""
        s = self.fsign(x)
        if not s:
            return _n(("down" if down else "up") + ("_sum" if total else ""), (x,), REAL)
        r = _n("mul", (x, const(1.0 - STEP if (s > 0) == down else 1.0 + STEP)), REAL)
        if not total:
            r = _n("sub" if down else "add", (r, const(ETA)), REAL)
        return r

    def fsign(self, x: Node) -> int:
        """+1 when x's float64 value is >= 0 at every point of the box (and of the declared
        ranges), -1 when <= 0, else 0. Rounding to nearest keeps a sign, so sums, products,
        quotients of known signs keep theirs; variables and box ends by their ranges; any
        other node by its enclosure over those ranges (intervals.py)."""
        memo = self.signs
        if x in memo:
            return memo[x]
        for n in post_order([x]):
            if n not in memo:
                memo[n] = self._fsign(n)
                if not memo[n] and n.type.numeric:           # else: its enclosure's sign
                    r = self.enclosure.walk(n)
                    memo[n] = 0 if r is None else 1 if r[0] >= 0 else -1 if r[1] <= 0 else 0
        return memo[x]

    def _fsign(self, n: Node) -> int:
        op = n.op
        if op == "const":
            v = n.value
            return 1 if isinstance(v, (int, float)) and v >= 0 else -1 if isinstance(v, (int, float)) \
                and v < 0 else 0
        if op == "var":
            r = self.ranges.get(n.value) if n.type.numeric else None
            return 0 if r is None else 1 if r[0] >= 0 else -1 if r[1] <= 0 else 0
        if op not in _STRUCTURAL:
            return 0
        s = [self.signs[a] for a in n.args]
        if op in ("sqrt", "abs"):
            return 1
        if op in ("neg",):
            return -s[0]
        if op == "to_real":
            return s[0]
        if op == "add":
            return s[0] if s[0] == s[1] else 0
        if op == "sub":
            return s[0] if s[0] == -s[1] else 0
        if op in ("mul", "div"):
            if op == "mul" and n.args[0] is n.args[1]:
                return 1
            return s[0] * s[1]
        if op == "max":
            return 1 if 1 in s else -1 if all(x == -1 for x in s) else 0
        if op == "min":
            return -1 if -1 in s else 1 if all(x == 1 for x in s) else 0
        return s[1] if s[1] == s[2] else 0                      # ite

    def sign(self, n: Node) -> int:
        """+1 when n >= 0 over the declared ranges, -1 when n <= 0, else 0."""
        s = self.static.walk(n)
        if s is None:
            return 0
        return 1 if s[0] >= 0 else -1 if s[1] <= 0 else 0

    def clip(self, lo: Node, n: Node) -> Node:
        """A rounded lower end kept at >= 0 where n cannot be negative."""
        if self.outward and lo.type.kind == "real" and self.sign(n) > 0 and self.fsign(lo) <= 0:
            return _n("max", (lo, const(0.0)), REAL)
        return lo

    # the rules ------------------------------------------------------------------------
    def _one(self, n: Node, a: list) -> Box | Cond:
        op = n.op
        if op == "var" and n.value in self.ends:
            lo, hi = self.ends[n.value]
            return Box(lo, hi)
        if not a or all(x.point for x in a):
            return Box(n, n) if n.type.kind != "bool" else Cond(n, n)
        if n.type.kind == "bool":
            return self._cond(n, a)
        box = getattr(self, "_" + op)(n, *a)
        if self.outward and may_overflow(self.static.walk(n)):
            box = Box(box.lo, box.hi, conj([box.ok, _n("finite", (box.lo,), BOOL),
                                            _n("finite", (box.hi,), BOOL)]))
        return box

    @staticmethod
    def _oks(*xs) -> Node:
        return conj([x.ok for x in xs])

    @staticmethod
    def _zero(n: Node) -> bool:
        """A constant 0 operand: x + 0 and x - 0 are exact (margins `e - 0.0`)."""
        return n.op == "const" and n.value == 0 and not isinstance(n.value, bool)

    def _add(self, n, a, b):
        t = n.type
        if self._zero(n.args[1]):
            return a
        if self._zero(n.args[0]):
            return b
        return Box(self.down(_n("add", (a.lo, b.lo), t), t, True),
                   self.up(_n("add", (a.hi, b.hi), t), t, True), self._oks(a, b))

    def _sub(self, n, a, b):
        t = n.type
        if self._zero(n.args[1]):
            return a
        return Box(self.down(_n("sub", (a.lo, b.hi), t), t, True),
                   self.up(_n("sub", (a.hi, b.lo), t), t, True), self._oks(a, b))

    def _neg(self, n, a):
        t = n.type
        return Box(_n("neg", (a.hi,), t), _n("neg", (a.lo,), t), a.ok)

    def _to_real(self, n, a):
        def r(x):
            return const(float(x.value)) if x.op == "const" else _n("to_real", (x,), REAL)
        return Box(r(a.lo), r(a.hi), a.ok)

    def _mul(self, n, a, b):
        t = n.type
        x, y = n.args
        zero = const(0) if t.kind == "int" else _ZERO

        def p(u, v):
            return _n("mul", (u, v), t)
        sx, sy = self.sign(x), self.sign(y)
        if x is y:                                          # a square
            if sx > 0:
                lo, hi = p(a.lo, a.lo), p(a.hi, a.hi)
            elif sx < 0:
                lo, hi = p(a.hi, a.hi), p(a.lo, a.lo)
            else:                                           # the end nearest 0, or 0
                m = _n("max", (a.lo, _n("neg", (a.hi,), t), zero), t)
                lo = p(m, m)
                hi = _n("max", (p(a.lo, a.lo), p(a.hi, a.hi)), t)
        elif sx and sy:                                     # both signs known: two corners
            if sx > 0 and sy > 0:
                lo, hi = p(a.lo, b.lo), p(a.hi, b.hi)
            elif sx < 0 and sy < 0:
                lo, hi = p(a.hi, b.hi), p(a.lo, b.lo)
            elif sx > 0:
                lo, hi = p(a.hi, b.lo), p(a.lo, b.hi)
            else:
                lo, hi = p(a.lo, b.hi), p(a.hi, b.lo)
        elif sy and b.point:                                # a box times a point of known sign
            lo, hi = (p(a.lo, y), p(a.hi, y)) if sy > 0 else (p(a.hi, y), p(a.lo, y))
        elif sx and a.point:
            lo, hi = (p(x, b.lo), p(x, b.hi)) if sx > 0 else (p(x, b.hi), p(x, b.lo))
        else:
            corners = tuple(dict.fromkeys((p(a.lo, b.lo), p(a.lo, b.hi), p(a.hi, b.lo), p(a.hi, b.hi))))
            lo = _n("min", corners, t) if len(corners) > 1 else corners[0]
            hi = _n("max", corners, t) if len(corners) > 1 else corners[0]
        return Box(self.clip(self.down(lo, t), n), self.up(hi, t), self._oks(a, b))

    def _div(self, n, a, b):
        t = REAL
        y = n.args[1]

        def q(u, v):
            return _n("div", (u, v), t)
        ok = self._oks(a, b)
        s = self.static.walk(y)
        if s is None or s[0] <= 0 <= s[1]:
            ok = conj([ok, disj([cmp("gt", b.lo, _ZERO), cmp("lt", b.hi, _ZERO)])])
        sy = self.sign(y)
        if b.point and sy and ok is self._oks(a, b):
            lo, hi = (q(a.lo, y), q(a.hi, y)) if sy > 0 else (q(a.hi, y), q(a.lo, y))
        else:
            corners = tuple(dict.fromkeys((q(a.lo, b.lo), q(a.lo, b.hi), q(a.hi, b.lo), q(a.hi, b.hi))))
            lo = _n("min", corners, t) if len(corners) > 1 else corners[0]
            hi = _n("max", corners, t) if len(corners) > 1 else corners[0]
        lo, hi = self.clip(self.down(lo, t), n), self.up(hi, t)
        if self.outward and ok is not self._oks(a, b):      # no bound where b may be 0
            hi = ite(ok, hi, const(math.inf))
        return Box(lo, hi, ok)

    def _sqrt(self, n, a):
        t = REAL
        if self.sign(n.args[0]) > 0 or self.fsign(a.lo) > 0:     # defined on the whole box
            return Box(self.clip(self.down(_n("sqrt", (a.lo,), t), t), n),
                       self.up(_n("sqrt", (a.hi,), t), t), a.ok)
        lo = self.clip(self.down(_n("sqrt", (_n("max", (a.lo, _ZERO), t),), t), t), n)
        hi = self.up(_n("sqrt", (_n("max", (a.hi, _ZERO), t),), t), t)
        return Box(lo, hi, conj([a.ok, cmp("ge", a.lo, _ZERO)]))

    def _abs(self, n, a):
        t = n.type
        s = self.sign(n.args[0])
        if s > 0:
            return a
        if s < 0:
            return self._neg(n, a)
        zero = const(0) if t.kind == "int" else _ZERO
        lo = _n("max", (a.lo, _n("neg", (a.hi,), t), zero), t)
        return Box(lo, _n("max", (_n("neg", (a.lo,), t), a.hi), t), a.ok)

    def _min(self, n, *a):
        t = n.type
        return Box(_n("min", tuple(x.lo for x in a), t), _n("min", tuple(x.hi for x in a), t),
                   self._oks(*a))

    def _max(self, n, *a):
        t = n.type
        return Box(_n("max", tuple(x.lo for x in a), t), _n("max", tuple(x.hi for x in a), t),
                   self._oks(*a))

    def _guard(self, n, c, a):
        """guard(c, v): v where c holds, undefined elsewhere - defined over the box only
        where c must hold (a condition of the temporal pass, ir/passes/temporal.py). Where
        it need not hold, nothing bounds v from above (an unknown tick in a window: the value
        could be any), so the runtime's upper end is +inf there: the status is uncertain, not
        violated, as docs/uncertainty.md says of a window with a doubtful tick."""
        known = conj([c.ok, c.must])
        hi = a.hi if not self.outward or known is TRUE else ite(known, a.hi, const(math.inf))
        return Box(a.lo, hi, conj([known, a.ok]))

    # quantifiers: member fields are points, a body may read boxed readings --------------
    def _q(self, n, op, body: Node) -> Node:
        return Node(op, (body,), n.value, n.type if op not in ("all", "any") else BOOL)

    def _members_ok(self, n, a) -> Node:
        return TRUE if a.ok is TRUE else Node("all", (a.ok,), n.value, BOOL)

    def _qmin(self, n, a):
        return Box(self._q(n, "qmin", a.lo), self._q(n, "qmin", a.hi), self._members_ok(n, a))

    def _qmax(self, n, a):
        return Box(self._q(n, "qmax", a.lo), self._q(n, "qmax", a.hi), self._members_ok(n, a))

    def _count(self, n, a):
        return Box(Node("count", (a.must,), n.value, n.type), Node("count", (a.may,), n.value, n.type),
                   self._members_ok(n, a))

    def _sum(self, n, a):
        """A sum over members of boxes: an int sum is exact; a real one is not bounded (its
        float64 rounding accumulates over the members), so the constraints that read it never
        hold robustly."""
        if n.type.kind != "real":
            return Box(self._q(n, "sum", a.lo), self._q(n, "sum", a.hi), self._members_ok(n, a))
        return Box(const(-math.inf), const(math.inf), FALSE)

    def _strict(self, n, a):
        t = n.type
        return Box(_n("strict", (a.lo,), t), _n("strict", (a.hi,), t), a.ok)

    def _ite(self, n, c, a, b):
        t = n.type
        if c.point:
            k = c.must
            return Box(ite(k, a.lo, b.lo), ite(k, a.hi, b.hi),
                       conj([c.ok, *([] if a.ok is TRUE else [_n("implies", (k, a.ok), BOOL)]),
                             *([] if b.ok is TRUE else [_n("implies", (neg_bool(k), b.ok), BOOL)])]))
        lo = ite(c.must, a.lo, ite(neg_bool(c.may), b.lo, _n("min", (a.lo, b.lo), t)))
        hi = ite(c.must, a.hi, ite(neg_bool(c.may), b.hi, _n("max", (a.hi, b.hi), t)))
        ok = conj([c.ok, *([] if a.ok is TRUE else [_n("implies", (c.may, a.ok), BOOL)]),
                   *([] if b.ok is TRUE else [_n("implies", (neg_bool(c.must), b.ok), BOOL)])])
        return Box(lo, hi, ok)

    # conditions ---------------------------------------------------------------------
    def _cond(self, n: Node, a: list) -> Cond:
        op = n.op
        if op in ("ge", "gt", "le", "lt", "eq", "ne"):
            x, y = a
            ok = self._oks(x, y)
            if op in ("ge", "gt"):
                return Cond(cmp(op, x.lo, y.hi), cmp(op, x.hi, y.lo), ok)
            if op in ("le", "lt"):
                return Cond(cmp(op, x.hi, y.lo), cmp(op, x.lo, y.hi), ok)
            same = conj([cmp("eq", x.lo, x.hi), cmp("eq", y.lo, y.hi), cmp("eq", x.lo, y.lo)])
            meet = conj([cmp("le", x.lo, y.hi), cmp("le", y.lo, x.hi)])
            return Cond(same, meet, ok) if op == "eq" else Cond(neg_bool(meet), neg_bool(same), ok)
        if op == "not":
            return Cond(neg_bool(a[0].may), neg_bool(a[0].must), a[0].ok)
        if op == "and":
            return Cond(conj([x.must for x in a]), conj([x.may for x in a]), self._oks(*a))
        if op == "or":
            return Cond(disj([x.must for x in a]), disj([x.may for x in a]), self._oks(*a))
        if op == "implies":
            p, q = a
            return Cond(disj([neg_bool(p.may), q.must]), disj([neg_bool(p.must), q.may]),
                        self._oks(p, q))
        if op in ("all", "any"):
            b = a[0]
            return Cond(Node(op, (b.must,), n.value, BOOL), Node(op, (b.may,), n.value, BOOL),
                        self._members_ok(n, b))
        if op == "guard":
            c, p = a
            return Cond(p.must, p.may, conj([c.ok, c.must, p.ok]))
        if op == "ite":
            c, p, q = a
            must = disj([conj([c.must, p.must]), conj([neg_bool(c.may), q.must]), conj([p.must, q.must])])
            may = disj([conj([c.may, p.may]), conj([neg_bool(c.must), q.may])])
            return Cond(must, may, self._oks(c, p, q))
        raise NotImplementedError(f"boxes: no rule for condition {op!r}")


class BoxIntervals(Intervals):
    """Intervals that also know the rounding operations of the box IR."""

    def walk_down(self, n, a):          # a step passes at most two floats, and 5e-324
        return (_next(_next(_next(a[0], -math.inf), -math.inf), -math.inf), a[1])

    def walk_up(self, n, a):
        return (a[0], _next(_next(_next(a[1], math.inf), math.inf), math.inf))

    walk_down_sum = walk_down
    walk_up_sum = walk_up


def robust_condition(boxes: Boxes, prepared: Node, iv=None) -> Node:
    """`prepared holds at every point of the box`, definedness included, as IR (exact
    mode): the must-condition of the box pass, where it is defined and ok."""
    c = boxes(prepared)
    return conj([defined(c.must, frozenset(), iv), c.ok, c.must])


__all__ = ["Boxes", "Box", "Cond", "BoxIntervals", "ROUND", "robust_condition", "FALSE"]
