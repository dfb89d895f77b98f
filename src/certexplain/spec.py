"""The typed model of a loaded envelope spec (what the loader produces)."""
from __future__ import annotations

from dataclasses import dataclass, field

from .ir import Node, Type


@dataclass(frozen=True)
class Variable:
    name: str                      # dotted: group.var
    group: str
    type: Type
    unit: str | None = None
    range: tuple[float, float] | None = None
    actionable: bool = False
    cost: float = 1.0
    doc: str = ""
    uncertainty: float = 0.0       # plus or minus this, in the variable's unit (real/int)

    @property
    def domain(self) -> tuple:
        """Values the variable may take: (lo, hi) for numbers, the values for enum/bool."""
        if self.type.kind == "bool":
            return (False, True)
        if self.type.kind == "enum":
            return self.type.values
        return self.range


@dataclass(frozen=True)
class Parameter:
    name: str
    value: float | int | bool
    type: Type
    unit: str | None = None
    range: tuple[float, float] | None = None
    doc: str = ""


@dataclass(frozen=True)
class Constraint:
    id: str
    holds: Node
    text: str
    says: str | None = None
    about: tuple[str, ...] = ()
    doc: str = ""
    variables: frozenset[str] = frozenset()
    parameters: frozenset[str] = frozenset()
    members: frozenset[tuple[str, str]] = frozenset()   # (collection, field) it reads
    binders: tuple[tuple[str, str], ...] = ()           # (member name, collection) of its
                                                        # outermost quantifiers ({w} in says)

    @property
    def collections(self) -> frozenset[str]:
        """The collections whose members it reads."""
        return frozenset(c for c, _ in self.members)


@dataclass(frozen=True)
class Behaviour:
    id: str
    requires: tuple[str, ...]
    fallback: str | None = None
    terminal: bool = False
    doc: str = ""


@dataclass(frozen=True)
class Property:
    id: str
    claim: Node
    text: str
    doc: str = ""


@dataclass(frozen=True)
class Assumption:
    id: str
    holds: Node
    text: str
    doc: str = ""


@dataclass(frozen=True, eq=False)
class Collection:
    """`[collections.NAME]`: 0..max like members (workers, forklifts), each with the same
    fields, and per-member definitions (IR over the member `self`)."""
    name: str
    max: int
    fields: dict[str, Variable]              # field name -> Variable named "NAME.field"
    defines: dict[str, Node] = field(default_factory=dict)
    define_text: dict[str, str] = field(default_factory=dict)
    doc: str = ""
    absent: str = "missing"                  # a state without the list: "missing" (a bad
                                             # reading, fail-safe) or "empty" (no members)


@dataclass(frozen=True)
class Problem:
    """A structural fault the loader found; fatal in a strict load, a `check` finding otherwise."""
    check: str
    subject: str
    message: str


@dataclass
class Spec:
    id: str
    version: str
    description: str
    file: str
    digest: str
    parameters: dict[str, Parameter]
    variables: dict[str, Variable]
    defines: dict[str, Node]
    define_text: dict[str, str]
    constraints: dict[str, Constraint]
    behaviours: dict[str, Behaviour]
    nominal: str
    properties: list[Property] = field(default_factory=list)
    assumptions: list[Assumption] = field(default_factory=list)
    lexicon: dict = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)
    raw: dict = field(default_factory=dict)
    source: str = ""
    vocabulary_digest: str = ""          # [lexicon], docs, says/about (certexplain.digest)
    collections: dict[str, Collection] = field(default_factory=dict)
    layout: object = None                # an instance's member slots (certexplain.members)
    dt: tuple[float, float] | None = None   # [time] dt: seconds between ticks (docs/spec.md, Time)

    @property
    def terminal(self) -> str | None:
        return next((b.id for b in self.behaviours.values() if b.terminal), None)

    def chain(self, start: str) -> list[str]:
        """The fallback chain from `start` (stops at a repeat or a dangling fallback)."""
        out, b = [], start
        while b in self.behaviours and b not in out:
            out.append(b)
            b = self.behaviours[b].fallback
        return out
