"""casadi backend: prepared IR -> smooth symbolic expressions for optimisation (IPOPT).

Pure translation. Real and int variables become SX symbols (ints are relaxed; callers
re-check), auxiliaries too; bool and enum variables must be fixed to values (IPOPT
optimises over continuous spaces). Strict comparisons are treated as non-strict and
`finite` as true: every answer is certified afterwards by the exact checks and the runtime
evaluator."""
from __future__ import annotations

import casadi as ca

from ..ir import Node, Walker

_FMIN = lambda *a: _fold(ca.fmin, a)
_FMAX = lambda *a: _fold(ca.fmax, a)


def _fold(fn, args):
    out = args[0]
    for b in args[1:]:
        out = fn(out, b)
    return out


class CasadiTranslator(Walker):
    name = "casadi"
    TABLE = {
        "add": lambda a, b: a + b, "sub": lambda a, b: a - b, "mul": lambda a, b: a * b,
        "div": lambda a, b: a / b, "neg": lambda a: -a, "abs": ca.fabs, "sqrt": ca.sqrt,
        "to_real": lambda a: a, "strict": lambda a: a, "finite": lambda a: 1,
        "lt": lambda a, b: a < b, "le": lambda a, b: a <= b, "gt": lambda a, b: a > b,
        "ge": lambda a, b: a >= b, "eq": lambda a, b: a == b, "ne": lambda a, b: a != b,
        "not": ca.logic_not, "implies": lambda a, b: ca.logic_or(ca.logic_not(a), b),
        "ite": ca.if_else, "min": _FMIN, "max": _FMAX, "guard": lambda c, a: a,
        "and": lambda *a: _fold(ca.logic_and, a), "or": lambda *a: _fold(ca.logic_or, a),
    }

    def __init__(self, spec, symbols: dict[str, object], fixed: dict[str, object]):
        super().__init__()
        self.spec, self.symbols, self.fixed = spec, symbols, fixed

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

    def walk_aux(self, n):
        return self.symbols[n.value]

    def term(self, node: Node):
        return self.walk(node)
