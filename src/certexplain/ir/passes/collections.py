"""Collections for the solvers: quantifiers over members unrolled into member slots.

`all / any / count / sum / min / max (E for w in C)` become ordinary IR over one slot per
member: slot i's fields are the variables `KEY_i.field` (KEY_i is `C[w1]` for a member with
id w1, `C[0]` for the first member without one). Where the number of members varies (check
and prove cover every count from 0 to max), slot i is present iff the count variable
`C.count` exceeds i, and each slot's part is guarded by that presence literal:

  all(E)    ->  and_i  ite(present_i, E_i, true)
  any(E)    ->  or_i   ite(present_i, E_i, false)
  count(E)  ->  sum_i  ite(present_i, ite(E_i, 1, 0), 0)
  sum(E)    ->  sum_i  ite(present_i, E_i, 0)
  min(E)    ->  min_i  ite(present_i, E_i, BIG)       (max: -BIG)

The guards are `ite`s, so an absent slot's values (free, inside their ranges) never make
the formula undefined (ir/passes/defined.py guards ite branches). `min` / `max` over members
appear in margins only (the parser turns comparisons with them into all / any), so BIG, the
largest float64 (2**53 for integers), stands for the infinity of an empty collection: a
margin that large holds, exactly as +inf does. With a fixed layout (explanations: the members
present in one state) every slot is present and the guards vanish. A collection whose member
list is unusable has no slots; its quantifiers then read only its count, whose (bad) reading
makes every constraint over it fail safe.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..nodes import (BOOL, FALSE, INT, QUANTIFIERS, REAL, TRUE, Node, cmp, conj, const, disj,
                     ite, var)
from ..walk import iter_nodes, post_order, substitute
from .intervals import MAXF

BIG_INT = 2 ** 53


@dataclass(frozen=True)
class Slots:
    """How one collection's members appear to the solvers."""
    collection: str
    keys: tuple[str, ...]            # slot prefixes, "C[w1]" / "C[0]"
    varies: bool = False             # presence is `C.count > i` (else every slot is present)
    bad: bool = False                # an unusable member list: no slots, only the count

    @property
    def count(self) -> str:
        return f"{self.collection}.count"


def count_var(collection: str) -> Node:
    return var(f"{collection}.count", INT)


class Unroll:
    """Quantifier nodes -> IR over member slots (see module doc). Memoised on nodes."""

    def __init__(self, slots: dict[str, Slots], types: dict[tuple[str, str], object]):
        self.slots, self.types = slots, types
        self.memo: dict[Node, Node] = {}

    def __call__(self, root: Node) -> Node:
        memo = self.memo
        if root in memo:
            return memo[root]
        for n in post_order([root]):
            if n in memo:
                continue
            args = tuple(memo[a] for a in n.args)
            if n.op in QUANTIFIERS:
                memo[n] = self._expand(n, args[0])
            else:
                memo[n] = n if args == n.args else Node(n.op, args, n.value, n.type)
        return memo[root]

    def _expand(self, q: Node, body: Node) -> Node:
        binder, cname = q.value
        s = self.slots[cname]
        cnt = count_var(cname)
        if s.bad:
            if q.type.kind == "bool":
                return cmp("ge", cnt, const(0))
            zero = Node("sub", (cnt, cnt), None, INT)
            return zero if q.type.kind == "int" else Node("to_real", (zero,), None, REAL)
        mine = {n for n in iter_nodes(body) if n.op == "field" and n.value[:2] == (binder, cname)}
        parts = []
        for i, key in enumerate(s.keys):
            b = substitute(body, {m: var(f"{key}.{m.value[2]}", m.type) for m in mine}) if mine else body
            p = cmp("gt", cnt, const(i)) if s.varies else TRUE
            parts.append((p, b))
        return _combine(q, parts)


def _zero(t) -> Node:
    return const(0) if t.kind == "int" else const(0.0)


def _big(t, sign: int) -> Node:
    return const(sign * BIG_INT) if t.kind == "int" else const(sign * MAXF)


def _sum(items: list[Node], t) -> Node:
    if not items:
        return _zero(t)
    out = items[0]
    for x in items[1:]:
        out = Node("add", (out, x), None, t)
    return out


def _combine(q: Node, parts: list[tuple[Node, Node]]) -> Node:
    op, t = q.op, q.type
    if op == "all":
        return conj([ite(p, b, TRUE) for p, b in parts])
    if op == "any":
        return disj([ite(p, b, FALSE) for p, b in parts])
    if op == "count":
        one, zero = const(1), const(0)
        return _sum([ite(p, Node("ite", (b, one, zero), None, INT), zero) for p, b in parts], INT)
    if op == "sum":
        return _sum([ite(p, b, _zero(t)) for p, b in parts], t)
    sign = 1 if op == "qmin" else -1
    items = [ite(p, b, _big(t, sign)) for p, b in parts]
    if not items:
        return _big(t, sign)
    if len(items) == 1:
        return items[0]
    return Node("min" if sign > 0 else "max", tuple(items), None, t)


__all__ = ["Unroll", "Slots", "count_var", "BIG_INT", "BOOL"]
