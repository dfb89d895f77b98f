"""The float model: IR over exact reals -> IR that describes the float64 runtime.

Every rounding operation (real + - * / and sqrt, each multiplication of an expanded power)
becomes an auxiliary `f` standing for its float64 result, with side conditions that hold
for IEEE round-to-nearest, where `r` is the exact result on the operands' own float values:
  bound      |f - r| <= u |r| + eta           (u = 2^-53, eta = 2^-1074)
  sign       r >= 0 -> f >= 0,  r <= 0 -> f <= 0
  monotone   r >= x -> f >= x and r <= x -> f <= x for each float operand x (a float is
             its own rounding, and rounding is monotone); the same for a float it is
             compared with; and for two roundings of the same operator (all pairs when
             there are few, else those sharing an operand) or compared with each other:
             r_i <= r_j -> f_i <= f_j
  shared     the same operation on the same operands is the same f (float64 is
             deterministic; nodes are hash-consed, so this is free)
A rounding of constants only is computed (the runtime's value) and kept as a constant,
with its exact pre-image remembered for the monotone pairs: that is what lets a sum of
non-negative terms be proved no smaller than a prefix of it.

The side conditions are conservative (the true float64 results satisfy them, whatever the
state), so a solver may assert them once and for all. `apply` rewrites a body; `sides`
gives every side condition the auxiliaries of some bodies need (pairs included).
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from ..nodes import REAL, Node, aux, cmp, const, implies
from ..walk import iter_nodes, post_order
from .prepare import fold_value

ROUNDING = frozenset({"add", "sub", "mul", "div", "sqrt"})
U = const(float(Fraction(1, 2 ** 53)))
ETA = const(5e-324)
_ZERO = const(0.0)
PAIR_ALL = 24                     # up to this many roundings of one operator: all pairs


@dataclass(frozen=True)
class Rounding:
    """One rounding: `result` (an aux, or a constant) is the float64 value of `exact`."""
    op: str
    operands: tuple[Node, ...]
    exact: Node
    result: Node


def _real(n: Node) -> Node:
    return n if n.type.kind == "real" else Node("to_real", (n,), None, REAL)


class FloatModel:
    """Rounding as bounded, sign-preserving, monotone auxiliaries (see module doc)."""

    def __init__(self, prefix: str = "fl"):
        self.prefix = prefix
        self.memo: dict[Node, Node] = {}
        self.rounding: dict[Node, Rounding] = {}       # result (aux or const) -> its rounding
        self._by_exact: dict[Node, Node] = {}
        self._own: dict[Node, list[Node]] = {}

    def apply(self, root: Node) -> Node:
        memo = self.memo
        if root in memo:
            return memo[root]
        for n in post_order([root]):
            if n in memo:
                continue
            args = tuple(memo[a] for a in n.args)
            if n.op in ROUNDING and n.type.kind == "real":
                memo[n] = self._round(n.op, args)
            else:
                memo[n] = n if args == n.args else Node(n.op, args, n.value, n.type)
        return memo[root]

    def _round(self, op: str, args: tuple[Node, ...]) -> Node:
        args = tuple(_real(a) for a in args)
        exact = Node(op, args, None, REAL)
        if exact in self._by_exact:
            return self._by_exact[exact]
        if all(a.op == "const" for a in args):
            v = fold_value(op, [float(a.value) for a in args])
            if v is not None:
                result = const(float(v))
                self.rounding[result] = self.rounding.get(result) or Rounding(op, args, exact, result)
                self._by_exact[exact] = result
                return result
        f = aux(f"{self.prefix}!{len(self._own) + 1}")
        self._by_exact[exact] = f
        self.rounding[f] = Rounding(op, args, exact, f)
        bound = Node("add", (Node("mul", (U, Node("abs", (exact,), None, REAL)), None, REAL), ETA),
                     None, REAL)
        own = [cmp("le", Node("sub", (f, exact), None, REAL), bound),
               cmp("le", Node("sub", (exact, f), None, REAL), bound),
               implies(cmp("ge", exact, _ZERO), cmp("ge", f, _ZERO)),
               implies(cmp("le", exact, _ZERO), cmp("le", f, _ZERO))]
        for x in dict.fromkeys(args):
            if _float_value(x):
                own += _monotone(exact, f, x, x)
        self._own[f] = own
        return f

    def sides(self, roots) -> list[Node]:
        """Side conditions of every auxiliary under the roots (and of those they mention),
        with the monotone pairs among their roundings."""
        found: list[Node] = []
        seen: set[Node] = set()
        todo = [n for r in roots for n in iter_nodes(r) if n in self.rounding]
        compares = [n for r in roots for n in iter_nodes(r)
                    if n.op in ("lt", "le", "gt", "ge", "eq", "ne") and n.args[0].type.numeric]
        while todo:
            f = todo.pop()
            if f in seen:
                continue
            seen.add(f)
            found.append(f)
            for n in iter_nodes(self.rounding[f].exact):
                if n in self.rounding and n not in seen:
                    todo.append(n)
        out: list[Node] = []
        for f in found:
            out += self._own.get(f, [])
        out += self._pairs(found, compares)
        return out

    def _pairs(self, found: list[Node], compares: list[Node]) -> list[Node]:
        by_op: dict[str, list[Rounding]] = {}
        for f in found:
            by_op.setdefault(self.rounding[f].op, []).append(self.rounding[f])
        groups: dict[tuple, list[Rounding]] = {}
        for op, items in by_op.items():
            if len(items) <= PAIR_ALL:                # few: every pair of the same operator
                groups[(op,)] = items
                continue
            for r in items:                           # many: those sharing an operand
                for x in dict.fromkeys(r.operands):
                    groups.setdefault((op, x), []).append(r)
        pairs: dict[tuple[Node, Node], None] = {}
        for items in groups.values():
            for i, a in enumerate(items):
                for b in items[i + 1:]:
                    if a.result is not b.result and (a.result.op == "aux" or b.result.op == "aux"):
                        pairs[(a.result, b.result)] = None
        for c in compares:
            x, y = c.args
            if (x in self.rounding or y in self.rounding) and x is not y:
                pairs[(x, y)] = None
        out: list[Node] = []
        for x, y in pairs:
            rx = self.rounding[x].exact if x in self.rounding else _real(x)
            ry = self.rounding[y].exact if y in self.rounding else _real(y)
            out += _monotone(rx, _real(x), ry, _real(y))
        return out


def _float_value(x: Node) -> bool:
    """x is a float64 value as it stands (a reading, an auxiliary, a non-zero constant),
    so that rounding it is the identity."""
    if x.op == "to_real":
        return x.args[0].op == "var"
    return x.type.kind == "real" and (x.op in ("var", "aux") or (x.op == "const" and x.value != 0))


def _monotone(rx: Node, fx: Node, ry: Node, fy: Node) -> list[Node]:
    """fl monotone: rx <= ry -> fx <= fy, and rx >= ry -> fx >= fy."""
    return [implies(cmp("le", rx, ry), cmp("le", fx, fy)),
            implies(cmp("ge", rx, ry), cmp("ge", fx, fy))]


__all__ = ["FloatModel", "Rounding", "ROUNDING"]
