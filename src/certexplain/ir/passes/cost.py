"""The counterfactual cost as IR: one definition of each metric, which every engine reads
(z3 and HiGHS translate it, the exact evaluator computes it, casadi minimises it).

  l1    sum of cost * |x - x0| over numbers, plus cost for each changed bool / enum
  l0    the number of changed variables (ties broken by l1)
  linf  the largest of those terms
  l2    sqrt of the sum of (cost * (x - x0))^2 over numbers, plus the discrete terms

`linear()` rewrites |.| and max into auxiliaries bounded from below (d >= x - x0,
d >= x0 - x; t >= each term): equivalent wherever the cost is only bounded from above or
minimised, which is how every engine uses it."""
from __future__ import annotations

from fractions import Fraction

from ..nodes import BOOL, INT, REAL, Node, aux, cmp, conj, const, var
from . import Lowered

METRICS = ("l1", "l0", "linf", "l2")


def _real(n: Node) -> Node:
    return n if n.type.kind == "real" else Node("to_real", (n,), None, REAL)


def _sum(items: list[Node], type_=REAL) -> Node:
    if not items:
        return const(0) if type_.kind == "int" else const(0.0)
    out = items[0]
    for x in items[1:]:
        out = Node("add", (out, x), None, type_)
    return out


class Cost:
    """The cost of moving the free variables away from their values in `state`."""

    def __init__(self, spec, state: dict, free: list[str], metric: str):
        if metric not in METRICS:
            raise ValueError(f"unknown metric {metric!r}")
        self.spec, self.metric, self.free = spec, metric, list(free)
        self.numeric = [v for v in free if spec.variables[v].type.numeric]
        self.discrete = [v for v in free if not spec.variables[v].type.numeric]
        self.x = {v: var(v, spec.variables[v].type) for v in free}
        self.x0 = {v: const(state[v], spec.variables[v].type) for v in free}
        self.weight = {v: Fraction(spec.variables[v].cost) for v in free}
        w = {v: const(float(spec.variables[v].cost)) for v in free}
        self.delta = {v: Node("sub", (_real(self.x[v]), _real(self.x0[v])), None, REAL)
                      for v in self.numeric}
        self.changed = {v: cmp("ne", self.x[v], self.x0[v]) for v in free}
        zero = const(0.0)
        self.term = {v: Node("mul", (w[v], Node("abs", (self.delta[v],), None, REAL)), None, REAL)
                     for v in self.numeric}
        self.term.update({v: Node("ite", (self.changed[v], w[v], zero), None, REAL)
                          for v in self.discrete})
        self.count = _sum([Node("ite", (self.changed[v], const(1), const(0)), None, INT)
                           for v in free], INT)
        self.l1 = _sum([self.term[v] for v in free])
        disc = [self.term[v] for v in self.discrete]
        if metric == "linf":
            self.objective = Node("max", tuple([zero] + [self.term[v] for v in free]), None, REAL) \
                if free else zero
        elif metric == "l2":
            sq = _sum([Node("mul", (m, m), None, REAL) for m in
                       (Node("mul", (w[v], self.delta[v]), None, REAL) for v in self.numeric)])
            # the pieces a bound on the objective is decided with, the root squared away
            self.squares, self.discrete_sum = sq, _sum(disc)
            self.objective = _sum([Node("sqrt", (sq,), None, REAL)] + disc)
        else:
            self.objective = self.l1

    def linear(self) -> Lowered:
        """The l1 / l0 / linf objective with |.| and max as auxiliaries bounded from below."""
        side, terms = [], {}
        for v in self.numeric:
            d = aux(f"cf.d.{v}")
            side += [cmp("ge", d, self.delta[v]),
                     cmp("ge", d, Node("neg", (self.delta[v],), None, REAL))]
            terms[v] = Node("mul", (const(float(self.weight[v])), d), None, REAL)
        for v in self.discrete:
            terms[v] = self.term[v]
        if self.metric == "linf":
            t = aux("cf.linf")
            side += [cmp("ge", t, const(0.0))] + [cmp("ge", t, terms[v]) for v in self.free]
            return Lowered(t, tuple(side))
        return Lowered(_sum([terms[v] for v in self.free]), tuple(side))

    def held(self, names) -> Node:
        """The named variables keep their values."""
        return conj([cmp("eq", self.x[v], self.x0[v]) for v in names])


__all__ = ["Cost", "METRICS", "BOOL"]
