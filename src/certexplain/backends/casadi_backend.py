"""casadi backend: smooth symbolic expressions for optimisation (IPOPT).

Real and int variables become SX symbols (ints are relaxed; callers re-check); bool and
enum variables must be fixed to values, since IPOPT optimises over continuous spaces.
Strict comparisons are treated as non-strict here; every answer is certified afterwards
by the exact z3 backend and the runtime evaluator."""
from __future__ import annotations

import casadi as ca

from ..ir import Node, Walker, fold, margin


class CasadiEncoder(Walker):
    name = "casadi"

    def __init__(self, spec, symbols: dict[str, ca.SX], fixed: dict[str, object]):
        super().__init__()
        self.spec, self.symbols, self.fixed = spec, symbols, fixed
        self.params = {p.name: p.value for p in spec.parameters.values()}

    def margin(self, node: Node) -> ca.SX:
        return self.walk(margin(node))

    def walk_const(self, n):
        if n.type.kind == "enum":
            return float(n.type.values.index(n.value))
        return float(n.value)

    def walk_var(self, n):
        if n.value in self.symbols:
            return self.symbols[n.value]
        v = self.fixed[n.value]
        t = self.spec.variables[n.value].type
        return float(t.values.index(v)) if t.kind == "enum" else float(v)

    def walk_param(self, n):
        return float(self.params[n.value])

    walk_add = lambda self, n, a, b: a + b
    walk_sub = lambda self, n, a, b: a - b
    walk_mul = lambda self, n, a, b: a * b
    walk_div = lambda self, n, a, b: a / b
    walk_neg = lambda self, n, a: -a
    walk_abs = lambda self, n, a: ca.fabs(a)
    walk_sqrt = lambda self, n, a: ca.sqrt(a)
    walk_pow = lambda self, n, a: a ** n.value
    walk_strict = lambda self, n, a: a
    walk_lt = lambda self, n, a, b: a < b
    walk_le = lambda self, n, a, b: a <= b
    walk_gt = lambda self, n, a, b: a > b
    walk_ge = lambda self, n, a, b: a >= b
    walk_eq = lambda self, n, a, b: a == b
    walk_ne = lambda self, n, a, b: a != b
    walk_not = lambda self, n, a: ca.logic_not(a)
    walk_implies = lambda self, n, a, b: ca.logic_or(ca.logic_not(a), b)
    walk_ite = lambda self, n, c, a, b: ca.if_else(c, a, b)

    walk_min = fold(ca.fmin)
    walk_max = fold(ca.fmax)
    walk_and = fold(ca.logic_and)
    walk_or = fold(ca.logic_or)
