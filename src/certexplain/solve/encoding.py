"""An envelope's lowered formulas as z3 terms, built once per mode and shared by every
question (explanations and verification alike). Each term comes with the z3 side
conditions of its auxiliaries; a Session asserts them whenever it uses the term."""
from __future__ import annotations

from functools import cached_property

import z3

from ..backends.z3backend import Z3Translator
from ..ir import Node


class Term:
    """A z3 term and the side conditions it needs (conservative: they only constrain
    auxiliaries, so asserting them anywhere is sound)."""
    __slots__ = ("term", "sides")

    def __init__(self, term, sides: tuple):
        self.term, self.sides = term, sides


class Encoding:
    """z3 terms of one envelope in one mode (`exact` | `float`); see ir/passes."""

    def __init__(self, env, mode: str):
        self.env, self.spec, self.mode = env, env.spec, mode
        self.lowering = env.lowering(mode)
        self.z3 = Z3Translator(env.spec)
        self._terms: dict[Node, Term] = {}

    def term(self, node: Node) -> Term:
        """z3 term of a prepared IR node (a condition or a number), lowered for this mode."""
        t = self._terms.get(node)
        if t is None:
            low = self.lowering.lower(node)
            walk = self.z3.walk
            t = Term(walk(low.body), tuple(walk(s) for s in low.side))
            self._terms[node] = t
        return t

    def condition(self, node: Node, *, lazy: bool = False) -> Term:
        """`node holds` (a spec-level condition) with the runtime's definedness."""
        return self.term(self.lowering.condition(node, lazy=lazy))

    def holds(self, cid: str) -> Term:
        return self.term(self.lowering.holds(cid))

    def permitted(self, b: str) -> Term:
        return self.term(self.lowering.permitted(b))

    def decision_of(self, candidate: str) -> Term:
        return self.term(self.lowering.decision_of(candidate))

    def decision(self) -> Term:
        """The decision as a function of the `candidate` constant."""
        return self.term(self.lowering.decision())

    def margin(self, node: Node) -> Term:
        return self.term(self.lowering.margin(node))

    @cached_property
    def domain(self) -> list:
        d = self.lowering.domain()
        return [] if d.op == "const" else [self.z3.walk(d)]

    def domain_of(self, names) -> list:
        d = self.lowering.domain(names)
        return [] if d.op == "const" else [self.z3.walk(d)]

    def var(self, name: str):
        return self.z3.variable(name)

    def behaviour(self, b: str):
        return self.z3.walk(self.lowering.behaviour(b))

    @cached_property
    def candidate(self):
        return self.z3.walk(self.lowering.candidate)

    @cached_property
    def decided(self):
        return self.z3.walk(self.lowering.decided)

    def value(self, name: str, v):
        return self.z3.value(name, v)

    def pin(self, state: dict, names) -> list:
        return self.z3.pin(state, names)

    def behaviour_of(self, model, term) -> str:
        return self.z3.read(model, term, self.lowering.behaviour_type)


__all__ = ["Encoding", "Term", "z3"]
