"""Dialogue memory M_t (paper Sec. II): the shared context that lets follow-ups compose.

It holds which decision (time) is under discussion, the constraints, entities and
hypothetical state last talked about, how deep the current "why" has gone, and a
feasible what-if waiting for "do it"."""
from __future__ import annotations

from dataclasses import dataclass, field

from .steps import Step


@dataclass
class Proposal:
    """A feasible what-if: the behaviour it reaches, the constraints to keep, and the
    hypothetical state S' it was judged in (with the variables it assumed changed)."""
    behaviour: str
    conditions: list[str]
    t: float | None
    state: dict = field(default_factory=dict)
    assumed: list[str] = field(default_factory=list)


@dataclass
class Memory:
    t: float | None = None                 # decision time under discussion
    behaviour: str | None = None           # the decision under discussion
    constraints: list[str] = field(default_factory=list)
    entities: list[str] = field(default_factory=list)
    steps: list[Step] = field(default_factory=list)     # the hypothetical, as steps from S_t
    target: str | None = None              # behaviour the hypothetical aims at
    depth: int = 0                         # 0 constraint, 1 values and margins, 2 sufficient reason
    proposal: Proposal | None = None
    last_intent: str | None = None
    history: list[tuple[str, str]] = field(default_factory=list)
    live: bool = False                     # a running robot: time moves on within one discussion
    binding: tuple = ()

    def forget(self) -> None:
        """No decision under discussion (the next question starts afresh)."""
        self.t = self.behaviour = None
        self.binding, self.depth, self.steps, self.target, self.proposal = (), 0, [], None, None

    def same(self, rec: dict) -> bool:
        """Is `rec` the decision under discussion? Over a recording, the same time and
        behaviour; live, the same behaviour for the same reason (binding constraints)."""
        if self.live:
            return (rec["behaviour"], tuple(rec.get("binding") or ())) == (self.behaviour, self.binding)
        return (rec["t"], rec["behaviour"]) == (self.t, self.behaviour)

    def discuss(self, rec: dict) -> None:
        """Move the discussion to the decision `rec`: if it is another decision, the
        why-depth and the hypothetical restart."""
        if not self.same(rec):
            self.depth = 0
            self.steps = []
            self.target = None
            self.proposal = None
        self.t, self.behaviour, self.binding = rec["t"], rec["behaviour"], tuple(rec.get("binding") or ())
