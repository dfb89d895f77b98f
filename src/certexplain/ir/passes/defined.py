"""Definedness guards: where evaluating an expression raises nothing and stays finite.

The runtime treats a constraint as violated where its margin cannot be computed: a
division by zero, a square root of a negative number, or an intermediate value that is not
a finite float64 (overflow). The solvers see the same thing as a condition in the IR:
  div(a, b)  needs b != 0          sqrt(x) needs x >= 0
  an operation that may overflow (its enclosure leaves the float64 range) needs
  finite(n): |n| <= the largest float64
`strict` placement (constraints: every operand is evaluated, except the branches of a
numeric `ite`, which need to be defined only when taken) and `lazy` placement (claims, as
Python's short-circuit evaluates them: `a and b` needs b defined only where a holds).
"""
from __future__ import annotations

from ..nodes import BOOL, Node, cmp, conj, const, implies, neg_bool
from ..walk import post_order

def _zero(n: Node) -> Node:
    return const(0) if n.type.kind == "int" else const(0.0)


def _own(m: Node, overflow, iv) -> list[Node]:
    """The condition m itself adds (beyond its operands'); none where the operand's
    enclosure `iv` shows it cannot fail."""
    out = []
    if m.op == "div":
        r = iv(m.args[1]) if iv else None
        if r is None or r[0] <= 0 <= r[1]:
            out.append(cmp("ne", m.args[1], _zero(m.args[1])))
    elif m.op == "sqrt":
        r = iv(m.args[0]) if iv else None
        if r is None or r[0] < 0:
            out.append(cmp("ge", m.args[0], _zero(m.args[0])))
    if m in overflow:
        out.append(Node("finite", (m,), None, BOOL))
    return out


def defined(root: Node, overflow: frozenset = frozenset(), iv=None) -> Node:
    """Strict definedness of root (see module doc); TRUE when nothing can fail."""
    d: dict[Node, Node] = {}
    for m in post_order([root]):
        if m.op == "ite":
            c, a, b = m.args
            d[m] = conj([d[c], implies(c, d[a]), implies(neg_bool(c), d[b])] + _own(m, overflow, iv))
        else:
            d[m] = conj([d[a] for a in m.args] + _own(m, overflow, iv))
    return d[root]


def defined_lazy(root: Node, overflow: frozenset = frozenset(), iv=None) -> Node:
    """Definedness under short-circuit evaluation (how the runtime evaluates a claim)."""
    d: dict[Node, Node] = {}
    for m in post_order([root]):
        op = m.op
        if op in ("and", "or"):
            parts, prefix = [], []
            for a in m.args:
                parts.append(implies(conj(prefix), d[a]) if prefix else d[a])
                prefix.append(a if op == "and" else neg_bool(a))
            d[m] = conj(parts)
        elif op == "implies":
            a, b = m.args
            d[m] = conj([d[a], implies(a, d[b])])
        elif op == "ite":
            c, a, b = m.args
            d[m] = conj([d[c], implies(c, d[a]), implies(neg_bool(c), d[b])] + _own(m, overflow, iv))
        else:
            d[m] = conj([d[a] for a in m.args] + _own(m, overflow, iv))
    return d[root]
