"""IR-to-IR rewrites every backend shares: negation normal form and margins.

Margins are themselves IR numeric expressions, so every numeric backend computes them the
same way:
  a >= b, a > b   ->  a - b          a <= b, a < b  ->  b - a
  a == b (numbers) -> -|a - b|       a != b (numbers) -> |a - b|
  strict forms (>, <, !=) map an exact 0 to the smallest negative float (op `strict`),
  so that margin >= 0 holds exactly when the comparison does
  enum/bool atoms  ->  +1 when they hold, -1 when not
  and -> min, or -> max (after pushing `not` down to the atoms)
  all(E for w in C) -> min(margin(E) for w in C) (+inf with no members), any -> max (-inf)
Both are iterative and memoised, so shared subterms stay shared and depth costs no stack.
"""
from __future__ import annotations

from .nodes import BOOL, FALSE, FLIP, ONE, TRUE, Node, conj, const, disj
from .types import join_numeric
from .walk import Walker

_MINUS_ONE = const(-1.0)
_BOOLEAN = frozenset({"and", "or", "not", "implies", "all", "any"})


def _structural(n: Node) -> bool:
    return n.op in _BOOLEAN or (n.op == "ite" and n.type.kind == "bool")


def nnf(root: Node, positive: bool = True) -> Node:
    """Negation normal form over and/or/atoms; implies and boolean ite are expanded."""
    memo: dict[tuple[Node, bool], Node] = {}
    stack = [(root, positive, False)]
    while stack:
        n, pol, ready = stack.pop()
        key = (n, pol)
        if key in memo:
            continue
        op = n.op
        if not _structural(n):
            if op in FLIP:
                memo[key] = n if pol else Node(FLIP[op], n.args, None, BOOL)
            elif op == "const":
                memo[key] = n if pol else const(not n.value)
            else:                                        # bool variable, or bool-valued leaf
                memo[key] = n if pol else Node("not", (n,), None, BOOL)
            continue
        kids = _kids(n, pol)
        if not ready:
            stack.append((n, pol, True))
            stack.extend((a, p, False) for a, p in kids if (a, p) not in memo)
            continue
        r = [memo[k] for k in kids]
        if op == "not":
            memo[key] = r[0]
        elif op in ("and", "or"):
            memo[key] = conj(r) if (op == "and") == pol else disj(r)
        elif op == "implies":                            # not a or b
            memo[key] = disj(r) if pol else conj(r)
        elif op in ("all", "any"):                       # not all(E) is any(not E)
            q = op if pol else ("any" if op == "all" else "all")
            memo[key] = Node(q, (r[0],), n.value, BOOL)
        else:                                            # ite: (c and a) or (not c and b)
            cp, cn, a, b = r
            memo[key] = disj([conj([cp, a]), conj([cn, b])])
    return memo[(root, positive)]


def _kids(n: Node, pol: bool) -> list[tuple[Node, bool]]:
    op = n.op
    if op == "not":
        return [(n.args[0], not pol)]
    if op in ("and", "or", "all", "any"):
        return [(a, pol) for a in n.args]
    if op == "implies":
        return [(n.args[0], not pol), (n.args[1], pol)]
    c, a, b = n.args
    return [(c, True), (c, False), (a, pol), (b, pol)]


class _Margin(Walker):
    """NNF node -> its margin; atoms are leaves of this walk."""
    name = "margin"

    def children(self, n):
        return n.args if n.op in ("and", "or", "all", "any") else ()

    def walk_and(self, n, *a):
        return Node("min", a, None, _join(a))

    def walk_or(self, n, *a):
        return Node("max", a, None, _join(a))

    def walk_all(self, n, a):
        return Node("qmin", (a,), n.value, a.type)

    def walk_any(self, n, a):
        return Node("qmax", (a,), n.value, a.type)

    def handler(self, op):
        if op in ("and", "or", "all", "any"):
            return super().handler(op)
        return self.atom

    def atom(self, n):
        op = n.op
        if op in FLIP and n.args[0].type.numeric:
            a, b = n.args
            t = join_numeric(a.type, b.type)
            if op in ("ge", "gt"):
                d = Node("sub", (a, b), None, t)
            elif op in ("le", "lt"):
                d = Node("sub", (b, a), None, t)
            elif op == "eq":
                return Node("neg", (Node("abs", (Node("sub", (a, b), None, t),), None, t),), None, t)
            else:
                d = Node("abs", (Node("sub", (a, b), None, t),), None, t)
            return Node("strict", (d,), None, t) if op in ("gt", "lt", "ne") else d
        if n is TRUE:
            return ONE
        if n is FALSE:
            return _MINUS_ONE
        return Node("ite", (n, ONE, _MINUS_ONE), None, ONE.type)     # bool / enum atom


def _join(items) -> object:
    t = items[0].type
    for x in items[1:]:
        t = join_numeric(t, x.type)
    return t


def margin(n: Node) -> Node:
    """Signed margin of a boolean node, >= 0 iff it holds (see module doc)."""
    return _Margin().walk(nnf(n))


def atoms(n: Node) -> list[Node]:
    """The top-level conjuncts of n's NNF (for solvers that take constraint lists)."""
    m = nnf(n)
    return list(m.args) if m.op == "and" else [m]
