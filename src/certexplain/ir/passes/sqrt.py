"""Square roots for solvers without a sqrt.

`square_away` (exact reals only): a comparison of a square root with a term is the same
condition over squares, wherever the root is defined (x >= 0, which the definedness guard
of every constraint and claim already requires):
  sqrt(x) >= b  iff  b <= 0 or x >= b*b        sqrt(x) <= b  iff  b >= 0 and x <= b*b
  sqrt(x) >  b  iff  b <  0 or x >  b*b        sqrt(x) <  b  iff  b >  0 and x <  b*b
  sqrt(x) == b  iff  b >= 0 and x == b*b       (!= its negation)
so a distance compared with a threshold becomes a polynomial condition with no auxiliary,
which z3's nonlinear engine decides far faster. Not in the float model: there the rounded
root is what the runtime compares.

`SqrtAux`: every other `sqrt(x)` becomes `y` with the side condition x >= 0 -> (y >= 0 and
y*y == x). Where x < 0 the runtime raises, so the definedness guard (x >= 0) already makes
the constraint violated; y is then free."""
from __future__ import annotations

from ..nodes import BOOL, REAL, Node, aux, cmp, conj, const, implies
from ..walk import iter_nodes, post_order

_ZERO = const(0.0)


_FLIP = {"ge": "le", "gt": "lt", "le": "ge", "lt": "gt", "eq": "eq", "ne": "ne"}


def _squared(op: str, x: Node, b: Node) -> Node:
    """sqrt(x) op b over squares (x >= 0 assumed)."""
    x = x if x.type.kind == "real" else Node("to_real", (x,), None, REAL)
    b = b if b.type.kind == "real" else Node("to_real", (b,), None, REAL)
    bb = Node("mul", (b, b), None, REAL)
    if op in ("ge", "gt"):
        return Node("or", (cmp("le" if op == "ge" else "lt", b, _ZERO), cmp(op, x, bb)), None, BOOL)
    if op in ("le", "lt"):
        return conj([cmp("ge" if op == "le" else "gt", b, _ZERO), cmp(op, x, bb)])
    same = conj([cmp("ge", b, _ZERO), cmp("eq", x, bb)])
    return same if op == "eq" else Node("not", (same,), None, BOOL)


def square_away(root: Node, memo: dict[Node, Node] | None = None) -> Node:
    """Comparisons of one square root with a term, rewritten over squares (see above)."""
    memo = {} if memo is None else memo
    if root in memo:
        return memo[root]
    for n in post_order([root]):
        if n in memo:
            continue
        args = tuple(memo[a] for a in n.args)
        if n.op in _FLIP and len(args) == 2 and (args[0].op == "sqrt") != (args[1].op == "sqrt") \
                and args[0].type.numeric and args[1].type.numeric:
            if args[0].op == "sqrt":
                memo[n] = _squared(n.op, args[0].args[0], args[1])
            else:
                memo[n] = _squared(_FLIP[n.op], args[1].args[0], args[0])
        else:
            memo[n] = n if args == n.args else Node(n.op, args, n.value, n.type)
    return memo[root]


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
