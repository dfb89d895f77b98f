"""The first passes every backend shares: parameters become their certified values, powers
become multiplications, and (optionally) constant subexpressions are computed.

`x ** k` is expanded into square-and-multiply, so the runtime, numpy, casadi and the
solvers all see the same sequence of float64 multiplications (the float model then rounds
each one). Folding computes a constant subexpression exactly as the runtime would (Python
float64 arithmetic); what the runtime could not compute (a division by zero, the square
root of a negative number, an overflow) is left in place for the definedness guard."""
from __future__ import annotations

import math

from ..nodes import FALSE, REAL, TRUE, Node, conj, const, disj, implies, ite, neg_bool
from ..walk import post_order

_FLOAT_OPS = {
    "to_real": float,
    "add": lambda a, b: a + b, "sub": lambda a, b: a - b, "mul": lambda a, b: a * b,
    "div": lambda a, b: a / b, "neg": lambda a: -a, "abs": abs, "sqrt": math.sqrt,
    "strict": lambda d: d if d != 0 else -5e-324,
}
_CMP = {"lt": lambda a, b: a < b, "le": lambda a, b: a <= b, "gt": lambda a, b: a > b,
        "ge": lambda a, b: a >= b, "eq": lambda a, b: a == b, "ne": lambda a, b: a != b}


def power(base: Node, k: int) -> Node:
    """base ** k (k >= 0) as square-and-multiply: x*x, (x*x)*x, (x*x)*(x*x), ..."""
    if k == 0:
        return const(1) if base.type.kind == "int" else const(1.0)
    result = None
    square = base
    while True:
        if k & 1:
            result = square if result is None else Node("mul", (result, square), None, base.type)
        k >>= 1
        if not k:
            return result
        square = Node("mul", (square, square), None, base.type)


_REAL_OPS = frozenset({"add", "sub", "mul", "div", "min", "max", "sqrt"})
_COMPARE = frozenset({"lt", "le", "gt", "ge", "eq", "ne"})


def to_real(n: Node) -> Node:
    if n.op == "const":
        return const(float(n.value))
    return Node("to_real", (n,), None, REAL)


def _coerce(n: Node, args: list[Node]) -> list[Node]:
    """Explicit int -> real conversions where a real operation reads an int operand."""
    if n.op in _REAL_OPS and n.type.kind == "real" or (n.op == "ite" and n.type.kind == "real"):
        first = 1 if n.op == "ite" else 0
        return args[:first] + [to_real(a) if a.type.kind == "int" else a for a in args[first:]]
    if n.op in _COMPARE and args[0].type.numeric and args[0].type.kind != args[1].type.kind:
        return [to_real(a) if a.type.kind == "int" else a for a in args]
    return args


def fold_value(op: str, values: list):
    """The runtime's value of op on constant operands, or None where it raises or overflows."""
    try:
        if op in _FLOAT_OPS:
            v = _FLOAT_OPS[op](*values)
        elif op == "min":
            v = min(values)
        elif op == "max":
            v = max(values)
        elif op in _CMP:
            return _CMP[op](*values)
        else:
            return None
    except (ZeroDivisionError, ValueError, OverflowError):
        return None
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


class Prepare:
    """Parameters -> constants, `pow` -> multiplications, and with `fold` the constant
    subexpressions computed. Memoised: one instance per envelope and mode."""

    def __init__(self, params: dict[str, object], fold: bool):
        self.params, self.fold = params, fold
        self.memo: dict[Node, Node] = {}

    def __call__(self, root: Node) -> Node:
        memo = self.memo
        if root in memo:
            return memo[root]
        for n in post_order([root]):
            if n in memo:
                continue
            memo[n] = self._one(n, [memo[a] for a in n.args])
        return memo[root]

    def _one(self, n: Node, args: list[Node]) -> Node:
        op = n.op
        if op == "param":
            return const(self.params[n.value], n.type)
        if op == "pow":
            m = power(args[0], n.value)
            return self._fold_all(m) if self.fold else m
        args = _coerce(n, args)
        m = n if tuple(args) == n.args else Node(op, tuple(args), n.value, n.type)
        return self._fold(m) if self.fold else m

    def _fold_all(self, m: Node) -> Node:
        out: dict[Node, Node] = {}
        for x in post_order([m]):
            args = tuple(out[a] for a in x.args)
            out[x] = self._fold(x if args == x.args else Node(x.op, args, x.value, x.type))
        return out[m]

    def _fold(self, m: Node) -> Node:
        op, args = m.op, m.args
        if not args:
            return m
        if all(a.op == "const" for a in args):
            if op in ("and", "or", "not", "implies", "ite"):
                return self._logic(m)
            v = fold_value(op, [a.value for a in args])
            if v is None:
                return m
            if isinstance(v, bool):
                return TRUE if v else FALSE
            return const(v, m.type)
        if op in ("and", "or", "implies", "ite", "not"):
            return self._logic(m)
        return m

    @staticmethod
    def _logic(m: Node) -> Node:
        op, a = m.op, m.args
        if op == "and":
            return conj(a)
        if op == "or":
            return disj(a)
        if op == "not":
            return neg_bool(a[0])
        if op == "implies":
            return implies(a[0], a[1])
        return ite(a[0], a[1], a[2])


__all__ = ["Prepare", "power", "fold_value", "to_real"]
