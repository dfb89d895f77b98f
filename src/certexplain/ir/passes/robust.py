"""The robust lowering: an envelope's conditions over boxes of fixed half-widths.

`RobustLowering(spec, widths)` is the exact-mode lowering in which a variable `x` with a
half-width `w` stands for its box `[max(x - w, low), min(x + w, high)]`: `holds(c)` is "c
holds at every point of the box around x", as the box pass (boxes.py) bounds it in exact
reals (what the runtime computes, without its outward rounding), definedness included;
`margin(node)` is the lower end of the margin's box. Everything built on `holds`
(permitted, the decision function) is robust too, so every engine that speaks the
lowering (cores, sufficient reasons, counterfactuals, check) answers robust questions
unchanged."""
from __future__ import annotations

from ..nodes import Node, cmp, conj, const, disj
from ..rewrite import margin as _margin
from ..walk import iter_nodes
from . import Lowering
from .boxes import BoxIntervals, Boxes
from .defined import defined
from .float_model import ROUNDING
from .intervals import may_overflow


class RobustLowering(Lowering):
    """Exact-mode lowering with each variable of `widths` read as a box around it."""

    def __init__(self, spec, widths: dict):
        super().__init__(spec, "exact")
        self.widths = dict(widths)
        ends = {}
        for name, w in self.widths.items():
            v = spec.variables[name]
            x = self.var(name)
            if v.type.kind == "int":
                w, lo_r, hi_r = const(int(w)), const(int(v.range[0])), const(int(v.range[1]))
            else:
                w, lo_r, hi_r = const(float(w)), const(float(v.range[0])), const(float(v.range[1]))
            lo = Node("max", (Node("sub", (x, w), None, v.type), lo_r), None, v.type)
            hi = Node("min", (Node("add", (x, w), None, v.type), hi_r), None, v.type)
            ends[name] = (lo, hi)
        self.boxes = Boxes(ends, self.intervals, outward=False)
        self.box_static = BoxIntervals({v.name: v.range for v in spec.variables.values()
                                        if v.range is not None}, self.params)

    def _defined(self, node: Node) -> Node:
        iv = self.box_static.walk
        over = frozenset(n for n in iter_nodes(node) if n.op in ROUNDING and n.type.kind == "real"
                         and may_overflow(iv(n)))
        return defined(node, over, iv)

    def holds(self, cid: str) -> Node:
        if cid not in self._holds:
            m = self.prepare(_margin(self.spec.constraints[cid].holds))
            b = self.boxes(m)
            if b.point:
                self._holds[cid] = self.condition(self.spec.constraints[cid].holds)
            else:
                self._holds[cid] = conj([self._defined(b.lo), self._defined(b.hi), b.ok,
                                         nonnegative(b.lo)])
        return self._holds[cid]

    def margin(self, node: Node) -> Node:
        """The lower end of the margin's box (the worst case over the box, bounded)."""
        return self.boxes(super().margin(node)).lo


def nonnegative(n: Node) -> Node:
    """`n >= 0` in exact reals, with differences, min, max and negations taken apart:
    `a - b >= 0` is `a >= b`, `min(a, b) >= 0` is `a >= 0 and b >= 0`, `max` an `or`. A bound
    `sqrt(s) - d >= 0` thus becomes `sqrt(s) >= d`, which the lowering squares away
    (sqrt.square_away): the solvers then see polynomials, not square roots."""
    op = n.op
    if op == "sub":
        return cmp("ge", n.args[0], n.args[1])
    if op == "neg":
        zero = const(0) if n.type.kind == "int" else const(0.0)
        return cmp("le", n.args[0], zero)
    if op == "min":
        return conj([nonnegative(a) for a in n.args])
    if op == "max":
        return disj([nonnegative(a) for a in n.args])
    zero = const(0) if n.type.kind == "int" else const(0.0)
    return cmp("ge", n, zero)


__all__ = ["RobustLowering", "nonnegative"]
