"""Answer objects of the explanation engines; each `.to_json()` is what the command prints."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..decision import margin_json
from ..state import jsonable


def _num(v):
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    return v


@dataclass
class ConstraintFact:
    """A constraint in one state: margin, the readings and definitions it uses, the certified
    thresholds (`P.name`) it compares against, and its `says` sentence."""
    id: str
    holds: bool
    margin: float
    values: dict[str, object]
    thresholds: dict[str, object]
    says: str
    about: dict[str, object] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"constraint": self.id, "holds": self.holds, "margin": margin_json(self.margin),
                "values": {k: jsonable(v) for k, v in self.values.items()},
                "thresholds": self.thresholds, "says": self.says,
                "about": {k: jsonable(v) for k, v in self.about.items()}}


def constraint_fact(env, cid: str, values: dict, margins: dict) -> ConstraintFact:
    """Gather what a constraint reads in a state (values from env.values)."""
    c = env.spec.constraints[cid]
    reads = {v: values.get(v) for v in env.spec.variables if v in c.variables}
    if c.members:                                   # every present member's fields it reads
        for k, v in values.items():
            head, _, f = k.rpartition(".")
            if head.endswith("]") and (head.split("[", 1)[0], f) in c.members:
                reads[k] = v
    for name in env.spec.defines:
        if name in c.about or _mentions(c.says, name):
            reads.setdefault(name, values.get(name))
    about = {a: values.get(a) for a in c.about if a not in reads}
    thresholds = {f"P.{p}": env.spec.parameters[p].value for p in sorted(c.parameters)}
    m = margins[cid]
    return ConstraintFact(cid, m >= 0, m, reads, thresholds, env.says(cid, None, values), about)


def _mentions(template: str | None, name: str) -> bool:
    return bool(template) and ("{" + name + "}" in template or "{" + name + ":" in template)


@dataclass
class WhyAnswer:
    """Why u_t: the binding constraints, the rest of C_t, and a sufficient reason.

    `binding` and `active` are ConstraintFacts; in JSON they are constraint ids, as in
    `decide`, and `constraints` carries every constraint's facts by id."""
    behaviour: str
    candidate: str
    request: str | None
    binding: list[ConstraintFact]
    active: list[ConstraintFact]
    sufficient_reason: dict | None
    sufficient_minimal: bool
    text: str
    input_errors: list = field(default_factory=list)
    note: str = ""
    constraints: dict[str, ConstraintFact] = field(default_factory=dict)
    members: dict[str, list[str]] = field(default_factory=dict)   # constraint -> member ids

    def to_json(self) -> dict:
        return {"behaviour": self.behaviour, "candidate": self.candidate, "request": self.request,
                "binding": [f.id for f in self.binding], "active": [f.id for f in self.active],
                "members": {k: list(v) for k, v in self.members.items()},
                "constraints": {c: f.to_json() for c, f in self.constraints.items()},
                "sufficient_reason": None if self.sufficient_reason is None else
                {k: jsonable(v) for k, v in self.sufficient_reason.items()},
                "sufficient_reason_minimal": self.sufficient_minimal,
                "sufficient_reason_note": self.note or None,
                "text": self.text, "input_errors": self.input_errors}


@dataclass
class WhyNotAnswer:
    """Why not B: its violated requirements and the blocking cores no action can lift."""
    behaviour: str
    decision: str
    permitted: bool
    violated: list[ConstraintFact]
    blocking_cores: list[tuple[str, ...]] | None
    cores_complete: bool
    fixable: bool | None
    text: str
    counterfactual: dict | None = None
    input_errors: list = field(default_factory=list)
    members: dict[str, list[str]] = field(default_factory=dict)   # constraint -> member ids

    def to_json(self) -> dict:
        return {"behaviour": self.behaviour, "decision": self.decision, "permitted": self.permitted,
                "members": {k: list(v) for k, v in self.members.items()},
                "violated": [{"constraint": f.id, "margin": margin_json(f.margin), "says": f.says,
                              "thresholds": f.thresholds,
                              "values": {k: jsonable(v) for k, v in f.values.items()}}
                             for f in self.violated],
                "blocking_cores": None if self.blocking_cores is None
                else [list(c) for c in self.blocking_cores],
                "cores_complete": self.cores_complete, "fixable": self.fixable,
                "counterfactual": self.counterfactual, "text": self.text,
                "input_errors": self.input_errors}


@dataclass
class Alternative:
    """One certified counterfactual state (the answer itself or one of its alternatives)."""
    status: str
    cost: float | None
    lower_bound: float | None
    changes: dict[str, dict]
    state: dict | None
    cost_exact: str | None = None            # exact rationals "p/q" beside the floats
    lower_bound_exact: str | None = None

    def to_json(self) -> dict:
        return {"status": self.status, "cost": self.cost, "lower_bound": self.lower_bound,
                "cost_exact": self.cost_exact, "lower_bound_exact": self.lower_bound_exact,
                "changes": {k: {"from": jsonable(v["from"]), "to": jsonable(v["to"])}
                            for k, v in self.changes.items()},
                "state": None if self.state is None else {k: jsonable(v) for k, v in self.state.items()}}


@dataclass
class CounterfactualAnswer:
    """The closest state permitting `target` (docs/spec.md), with its certificate status."""
    target: str
    metric: str
    status: str                         # optimal / feasible / infeasible / unknown
    cost: float | None
    lower_bound: float | None
    changes: dict[str, dict]
    state: dict | None
    blocking_cores: list[tuple[str, ...]]
    alternatives: list[Alternative]
    text: str
    reason: str = ""
    input_errors: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    cost_exact: str | None = None            # exact rationals "p/q" beside the floats
    lower_bound_exact: str | None = None

    def to_json(self) -> dict:
        out = Alternative(self.status, self.cost, self.lower_bound, self.changes, self.state,
                          self.cost_exact, self.lower_bound_exact).to_json()
        out.update({"target": self.target, "metric": self.metric,
                    "blocking_cores": [list(c) for c in self.blocking_cores],
                    "alternatives": [a.to_json() for a in self.alternatives],
                    "text": self.text, "reason": self.reason or None,
                    "input_errors": self.input_errors, "stats": self.stats})
        return {"status": out.pop("status"), **out}


@dataclass
class WhatIfAnswer:
    """The decision in the hypothetical state S' (same P), and the target's fate there."""
    changes: dict[str, dict]
    before: str
    decision: object                    # certexplain.decision.Decision in S'
    target: str | None
    target_permitted: bool | None
    counterfactual: CounterfactualAnswer | None
    text: str

    @property
    def state(self) -> dict:
        return self.decision.state

    def to_json(self) -> dict:
        return {"changes": {k: {"from": jsonable(v["from"]), "to": jsonable(v["to"])}
                            for k, v in self.changes.items()},
                "before": self.before, "behaviour": self.decision.behaviour,
                "decision": self.decision.to_json(), "target": self.target,
                "target_permitted": self.target_permitted,
                "counterfactual": None if self.counterfactual is None else self.counterfactual.to_json(),
                "state": {k: jsonable(v) for k, v in self.decision.state.items()},
                "text": self.text}
