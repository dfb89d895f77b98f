"""Square roots as auxiliaries, for solvers without a sqrt: `sqrt(x)` becomes `y` with the
side condition x >= 0 -> (y >= 0 and y*y == x). Where x < 0 the runtime raises, so the
definedness guard (x >= 0) already makes the constraint violated; y is then free."""
from __future__ import annotations

from ..nodes import BOOL, REAL, Node, aux, cmp, conj, const, implies
from ..walk import iter_nodes, post_order

_ZERO = const(0.0)


class SqrtAux:
    """sqrt(x) -> an auxiliary with its defining side condition (memoised, shared)."""

    def __init__(self, prefix: str = "sqrt"):
        self.prefix = prefix
        self.memo: dict[Node, Node] = {}
        self.side: dict[Node, Node] = {}          # aux -> its side condition

    def apply(self, root: Node) -> Node:
        memo = self.memo
        if root in memo:
            return memo[root]
        for n in post_order([root]):
            if n in memo:
                continue
            args = tuple(memo[a] for a in n.args)
            if n.op == "sqrt":
                x = args[0] if args[0].type.kind == "real" else Node("to_real", args, None, REAL)
                y = aux(f"{self.prefix}!{len(self.side) + 1}")
                self.side[y] = implies(cmp("ge", x, _ZERO),
                                       conj([cmp("ge", y, _ZERO),
                                             cmp("eq", Node("mul", (y, y), None, REAL), x)]))
                memo[n] = y
            else:
                memo[n] = n if args == n.args else Node(n.op, args, n.value, n.type)
        return memo[root]

    def sides(self, roots) -> list[Node]:
        out, seen, todo = [], set(), [n for r in roots for n in iter_nodes(r) if n in self.side]
        while todo:
            y = todo.pop()
            if y in seen:
                continue
            seen.add(y)
            out.append(self.side[y])
            todo += [n for n in iter_nodes(self.side[y]) if n in self.side and n not in seen]
        return out


__all__ = ["SqrtAux", "BOOL"]
