"""Lowering: the chain of IR-to-IR passes between a spec's expressions and a solver.

  prepare      parameters -> values, powers -> multiplications (exact mode: constants folded)
  defined      the runtime's definedness (/0, sqrt of a negative, overflow) as a condition
  nnf          negation normal form of conditions
  decision     permitted(b), decision_of(candidate), decision(candidate term)
  float_model  (float mode) each rounding operation -> an auxiliary with its side conditions
  sqrt         square roots -> auxiliaries with their side conditions
  cost         (explain/) the counterfactual objective

`Lowering(spec, mode)` runs them, memoised per envelope and mode. `lower(...)` returns a
`Lowered`: the body and every side condition its auxiliaries need, so no caller can forget
them; backends then only translate operators.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from ..nodes import BOOL, Node, cmp, conj, const, var
from ..rewrite import margin, nnf
from ..walk import iter_nodes
from . import decision as _decision
from .defined import defined, defined_lazy
from .float_model import ROUNDING, FloatModel
from .intervals import Intervals, may_overflow
from .prepare import Prepare
from .sqrt import SqrtAux

MODES = ("exact", "float")


@dataclass(frozen=True)
class Lowered:
    """A lowered formula: `body` and the side conditions of the auxiliaries it uses (each
    conservative: it constrains only auxiliaries, so it may be asserted once, anywhere)."""
    body: Node
    side: tuple[Node, ...] = ()


class Lowering:
    """The passes for one envelope in one mode: `exact` (reals, as the solvers reason) or
    `float` (the float64 runtime, rounding included: what `prove` certifies)."""

    def __init__(self, spec, mode: str = "exact"):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.spec, self.mode = spec, mode
        self.params = {p.name: p.value for p in spec.parameters.values()}
        self.prepare = Prepare(self.params, fold=mode == "exact")
        self.intervals = Intervals({v.name: v.range for v in spec.variables.values()
                                    if v.range is not None}, self.params)
        self.float = FloatModel() if mode == "float" else None
        self.sqrt = SqrtAux()
        self._holds: dict[str, Node] = {}

    # the state ----------------------------------------------------------------
    def var(self, name: str) -> Node:
        v = self.spec.variables[name]
        return var(name, v.type)

    @cached_property
    def variables(self) -> dict[str, Node]:
        return {name: self.var(name) for name in self.spec.variables}

    def domain(self, names=None) -> Node:
        """The declared ranges of the numeric variables (bool/enum domains are their sorts)."""
        parts = []
        for name in (self.spec.variables if names is None else names):
            v = self.spec.variables[name]
            if v.range is not None:
                x = self.variables[name]
                lo, hi = (int(r) for r in v.range) if v.type.kind == "int" else (float(r) for r in v.range)
                parts += [cmp("ge", x, const(lo, v.type)), cmp("le", x, const(hi, v.type))]
        return conj(parts)

    # conditions -----------------------------------------------------------------
    def overflow(self, node: Node) -> frozenset[Node]:
        """Operations under node whose value may leave the float64 range somewhere."""
        iv = self.intervals.walk
        return frozenset(n for n in iter_nodes(node) if n.op in ROUNDING and n.type.kind == "real"
                         and may_overflow(iv(n)))

    def condition(self, node: Node, *, lazy: bool = False) -> Node:
        """`node holds` as the runtime decides it: defined there, and true. Strict
        definedness over the margin for constraints; short-circuit (`lazy`) for claims."""
        p = self.prepare(node)
        if lazy:
            return conj([defined_lazy(p, self.overflow(p), self.intervals.walk), nnf(p)])
        m = self.prepare(margin(node))
        return conj([self.defined(m), nnf(p)])

    def defined(self, node: Node) -> Node:
        """Where the runtime computes node (prepared, numeric or boolean) without failing."""
        return defined(node, self.overflow(node), self.intervals.walk)

    def holds(self, cid: str) -> Node:
        if cid not in self._holds:
            self._holds[cid] = self.condition(self.spec.constraints[cid].holds)
        return self._holds[cid]

    def margin(self, node: Node) -> Node:
        return self.prepare(margin(node))

    def permitted(self, b: str) -> Node:
        return _decision.permitted(self.spec, b, self.holds)

    def decision_of(self, candidate: str) -> Node:
        return _decision.decision_of(self.spec, candidate, self.holds)

    def decision(self, candidate: Node | None = None) -> Node:
        if candidate is None:
            candidate = self.candidate
        return _decision.decision(self.spec, candidate, self.holds)

    @cached_property
    def behaviour_type(self):
        return _decision.behaviour_type(self.spec)

    def behaviour(self, b: str) -> Node:
        return _decision.behaviour(self.spec, b)

    @cached_property
    def candidate(self) -> Node:
        return var("candidate", self.behaviour_type)

    @cached_property
    def decided(self) -> Node:
        return var("decision", self.behaviour_type)

    # to the solvers ---------------------------------------------------------------
    def lower(self, body: Node) -> Lowered:
        """Auxiliaries for rounding (float mode) and sqrt, with all their side conditions."""
        b = self.float.apply(body) if self.float is not None else body
        sides = self.float.sides([b]) if self.float is not None else []
        b = self.sqrt.apply(b)
        sides = [self.sqrt.apply(s) for s in sides]
        sides += self.sqrt.sides([b, *sides])
        return Lowered(b, tuple(dict.fromkeys(sides)))


__all__ = ["Lowering", "Lowered", "MODES", "BOOL"]
