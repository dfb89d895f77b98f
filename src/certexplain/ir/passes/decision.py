"""The controller's decision function as IR: permitted(b), decision_of(candidate) and the
decision as a function of a candidate term.

`holds` gives, per constraint id, the condition under which it holds (definedness
included); everything else is built here once, so every engine and solver reads the same
decision function. decision_of(c) is the first permitted behaviour along c's fallback
chain, else the terminal behaviour (the controller's fail-safe); chains that share a tail
share its subterm (nodes are hash-consed)."""
from __future__ import annotations

from typing import Callable

from ..nodes import Node, cmp, conj, const, ite
from ..types import Type, enum


def behaviour_type(spec) -> Type:
    """The enum type of behaviour names (what `decision` and `candidate` have)."""
    return enum("behaviour", list(spec.behaviours))


def behaviour(spec, b: str) -> Node:
    return const(b, behaviour_type(spec))


def permitted(spec, b: str, holds: Callable[[str], Node]) -> Node:
    return conj([holds(c) for c in spec.behaviours[b].requires])


def decision_of(spec, candidate: str, holds: Callable[[str], Node]) -> Node:
    term = behaviour(spec, spec.terminal)
    for b in reversed(spec.chain(candidate)):
        term = ite(permitted(spec, b, holds), behaviour(spec, b), term)
    return term


def decision(spec, candidate: Node, holds: Callable[[str], Node]) -> Node:
    """The decision for the candidate term `candidate` (of the behaviour type)."""
    names = list(spec.behaviours)
    term = decision_of(spec, names[-1], holds)
    for b in reversed(names[:-1]):
        term = ite(cmp("eq", candidate, behaviour(spec, b)), decision_of(spec, b, holds), term)
    return term
