"""Exact evaluator: prepared IR at one state, in exact rational arithmetic.

Numbers are Fraction intervals [lo, hi] (a point when lo == hi); only square roots of
non-squares are not points, and they are refined until the question is decided. A
comparison the intervals cannot decide is `None` (undecided); the caller then asks a
solver. Used to certify printed counterfactual states and to compute costs exactly."""
from __future__ import annotations

import weakref
from fractions import Fraction
from math import isqrt

from ..ir import Node, Walker
from ..ir.passes.intervals import MAXF

_MAXF = Fraction(MAXF)


class Undecided(Exception):
    """The value cannot be decided at this precision."""


class Undefined(Exception):
    """The runtime cannot compute this (division by zero, sqrt of a negative number)."""


def _sqrt_bounds(q: Fraction, bits: int) -> tuple[Fraction, Fraction]:
    if q < 0:
        raise Undefined("sqrt of a negative number")
    num, den = q.numerator, q.denominator
    r = isqrt(num * den)
    if r * r == num * den:
        v = Fraction(r, den)
        return v, v
    scale = 1 << bits
    s = isqrt(num * den * scale * scale)
    return Fraction(s, den * scale), Fraction(s + 1, den * scale)


def _mul(a, b):
    p = [x * y for x in a for y in b]
    return (min(p), max(p))


def _cmp(op: str, a, b):
    if op in ("eq", "ne") and not isinstance(a, tuple):
        return (a == b) if op == "eq" else (a != b)
    lo_a, hi_a = a
    lo_b, hi_b = b
    if op in ("ge", "lt"):
        if lo_a >= hi_b:
            r = True
        elif hi_a < lo_b:
            r = False
        else:
            raise Undecided
        return r if op == "ge" else not r
    if op in ("le", "gt"):
        if hi_a <= lo_b:
            r = True
        elif lo_a > hi_b:
            r = False
        else:
            raise Undecided
        return r if op == "le" else not r
    if lo_a == hi_a == lo_b == hi_b:
        return (lo_a == lo_b) if op == "eq" else (lo_a != lo_b)
    if hi_a < lo_b or hi_b < lo_a:
        return op == "ne"
    raise Undecided


class Exact(Walker):
    """node -> value at `state`: (lo, hi) Fractions, bool, or an enum value string."""
    name = "exact"

    def __init__(self, state: dict, bits: int = 128):
        super().__init__()
        self.state, self.bits = state, bits

    def walk_const(self, n):
        if n.type.numeric:
            v = Fraction(n.value)
            return (v, v)
        return n.value

    def walk_var(self, n):
        v = self.state[n.value]
        if n.type.numeric:
            f = Fraction(v)
            return (f, f)
        return v

    def walk_param(self, n):
        v = Fraction(self.state[f"P.{n.value}"])
        return (v, v) if n.type.numeric else self.state[f"P.{n.value}"]

    def walk_pow(self, n, a):
        out = (Fraction(1), Fraction(1))
        for _ in range(n.value):
            out = _mul(out, a)
        return out

    walk_to_real = lambda self, n, a: a
    walk_add = lambda self, n, a, b: (a[0] + b[0], a[1] + b[1])
    walk_sub = lambda self, n, a, b: (a[0] - b[1], a[1] - b[0])
    walk_mul = lambda self, n, a, b: _mul(a, b)
    walk_neg = lambda self, n, a: (-a[1], -a[0])

    def walk_div(self, n, a, b):
        if b[0] <= 0 <= b[1]:
            if b[0] == b[1] == 0:
                raise Undefined("division by zero")
            raise Undecided
        return _mul(a, (1 / b[1], 1 / b[0]))

    def walk_abs(self, n, a):
        if a[0] >= 0:
            return a
        if a[1] <= 0:
            return (-a[1], -a[0])
        return (Fraction(0), max(-a[0], a[1]))

    def walk_sqrt(self, n, a):
        if a[1] < 0:
            raise Undefined("sqrt of a negative number")
        if a[0] < 0:
            raise Undecided
        lo = _sqrt_bounds(a[0], self.bits)[0]
        hi = _sqrt_bounds(a[1], self.bits)[1]
        return (lo, hi)

    def walk_min(self, n, *a):
        return (min(x[0] for x in a), min(x[1] for x in a))

    def walk_max(self, n, *a):
        return (max(x[0] for x in a), max(x[1] for x in a))

    def walk_strict(self, n, a):
        if a[0] == a[1] == 0:
            v = Fraction(-5e-324)
            return (v, v)
        if a[0] <= 0 <= a[1]:
            raise Undecided
        return a

    def walk_finite(self, n, a):
        if -_MAXF <= a[0] and a[1] <= _MAXF:
            return True
        if a[0] > _MAXF or a[1] < -_MAXF:
            return False
        raise Undecided

    walk_lt = lambda self, n, a, b: _cmp("lt", a, b)
    walk_le = lambda self, n, a, b: _cmp("le", a, b)
    walk_gt = lambda self, n, a, b: _cmp("gt", a, b)
    walk_ge = lambda self, n, a, b: _cmp("ge", a, b)
    walk_eq = lambda self, n, a, b: _cmp("eq", a, b)
    walk_ne = lambda self, n, a, b: _cmp("ne", a, b)
    walk_not = lambda self, n, a: not a
    walk_and = lambda self, n, *a: all(a)
    walk_or = lambda self, n, *a: any(a)
    walk_implies = lambda self, n, a, b: (not a) or b

    def children(self, n):
        return n.args[:1] if n.op == "ite" else n.args

    def walk_guard(self, n, c, a):
        if not c:
            raise Undefined("not known at this tick")
        return a

    def walk_ite(self, n, c):
        return self.walk(n.args[1] if c else n.args[2])


_COMPILED: "weakref.WeakKeyDictionary[Node, object]" = weakref.WeakKeyDictionary()


def compiled(node: Node):
    """node as generated Python over Fractions (the runtime's code generator with exact
    constants), or None when it has a square root (not rational): `f(state) -> value`."""
    f = _COMPILED.get(node)
    if f is None:
        from ..ir import iter_nodes, variables
        from .runtime import GLOBALS, _Codegen
        if any(n.op in ("sqrt", "param", "pow") for n in iter_nodes(node)):
            f = False                        # irrational, or not prepared: the interval walk
        else:
            consts: dict[Node, str] = {}
            ns = dict(GLOBALS)

            def literal(n: Node) -> str:
                if not n.type.numeric:
                    return repr(n.value)
                if n not in consts:
                    consts[n] = f"k{len(consts)}"
                    ns[consts[n]] = Fraction(n.value)
                return consts[n]
            names = sorted(variables(node))
            loc = {v: f"v{i}" for i, v in enumerate(names)}
            gen = _Codegen(loc, lambda n: False, lazy=False, literal=literal)
            out = gen.value(node, {}, "    ")
            src = ["def f(s):"] + [f"    {loc[v]} = _F(s[{v!r}]) if s[{v!r}].__class__ is float "
                                   f"else s[{v!r}]" for v in names] + gen.lines + [f"    return {out}"]
            ns["_F"] = Fraction
            exec(compile("\n".join(src), "<certexplain-exact>", "exec"), ns)
            f = ns["f"]
        _COMPILED[node] = f
    return f or None


def holds_exactly(node: Node, state: dict) -> bool | None:
    """Does the prepared condition hold at state in exact arithmetic? None: undecided (a
    square root too close to call), so ask a solver."""
    f = compiled(node)
    if f is not None:
        try:
            return bool(f(state))
        except (ZeroDivisionError, ValueError, OverflowError, TypeError):
            return False
    for bits in (128, 1024):
        try:
            return bool(Exact(state, bits).walk(node))
        except Undecided:
            continue
        except (Undefined, ZeroDivisionError):
            return False
    return None


def value(node: Node, state: dict) -> tuple[Fraction, Fraction]:
    """The exact value of a prepared numeric node at state, as an enclosing interval."""
    f = compiled(node)
    if f is not None:
        v = Fraction(f(state))
        return (v, v)
    return Exact(state).walk(node)
