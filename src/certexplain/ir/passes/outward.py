"""Outward rounding in the float model: the box IR's `down`/`up` steps as auxiliaries.

Runs after float_model (which turns each rounding operation into an auxiliary `f` with
its exact pre-image `r`): `down(f)` becomes an auxiliary `d` with
  d <= r   and   d <= f        (one step below round-to-nearest is below the exact value)
and `up(f)` one with d >= r and d >= f; `down_sum`/`up_sum` (of a sum) add f = 0 -> d = 0
(a float64 sum is zero only when it is exact). Each is a fact of IEEE round-to-nearest
followed by nextafter, so asserting them is sound; they are what lets a solver prove that
the runtime's box bound lies below every value the controller computes in the box."""
from __future__ import annotations

from ..nodes import REAL, Node, aux, cmp, conj, const, implies
from ..walk import post_order
from .boxes import ROUND

_ZERO = const(0.0)


class Outward:
    """down/up -> auxiliaries with their side conditions (after a FloatModel)."""

    def __init__(self, float_model, prefix: str = "ow"):
        self.fm, self.prefix = float_model, prefix
        self.memo: dict[Node, Node] = {}
        self.side: list[Node] = []

    def exact(self, x: Node) -> Node:
        r = self.fm.rounding.get(x)
        return r.exact if r is not None else x

    def apply(self, root: Node) -> Node:
        memo = self.memo
        if root in memo:
            return memo[root]
        for n in post_order([root]):
            if n in memo:
                continue
            args = tuple(memo[a] for a in n.args)
            if n.op in ROUND:
                x = args[0]
                d = aux(f"{self.prefix}!{len(self.side) + 1}", REAL)
                r = self.exact(x)
                rel = "le" if n.op.startswith("down") else "ge"
                conds = [cmp(rel, d, r), cmp(rel, d, x)]
                if n.op.endswith("_sum"):
                    conds.append(implies(cmp("eq", x, _ZERO), cmp("eq", d, _ZERO)))
                self.side.append(conj(conds))
                memo[n] = d
            else:
                memo[n] = n if args == n.args else Node(n.op, args, n.value, n.type)
        return memo[root]


def lower_outward(lowering, body: Node):
    """`Lowering.lower` for box IR in float mode: float model, outward steps, sqrt."""
    from . import Lowered
    fm = lowering.float
    b = fm.apply(body)
    sides = fm.sides([b])
    ow = Outward(fm)
    b = ow.apply(b)
    sides = [ow.apply(s) for s in sides] + ow.side
    b = lowering.sqrt.apply(b)
    sides = [lowering.sqrt.apply(s) for s in sides]
    sides += lowering.sqrt.sides([b, *sides])
    return Lowered(b, tuple(dict.fromkeys(sides)))


__all__ = ["Outward", "lower_outward"]
