"""Sufficient reasons: a subset-minimal set of a state's facts (variable = value) such that
every state in the declared domain agreeing on them gets the same decision for the same
candidate (a prime-implicant explanation, proved with z3, never sampled).

Deletion over fact literals (`variable == value`): a fact is dropped when the rest still
entail the decision (unsat of `decision != u`), and every unsat answer trims the set to
the solver's unsat core at once. Facts about variables that no constraint on the
candidate's chain reads are dropped without a check (the decision term does not mention
them)."""
from __future__ import annotations

from dataclasses import dataclass

from ..solve import UNSAT, SAT, Deadline, Session
from .cores import bad_readings, reads


@dataclass
class SufficientReason:
    facts: dict[str, object] | None     # None when it could not be computed (see note)
    minimal: bool                       # every fact proved necessary
    note: str = ""


def sufficient_reason(env, state: dict, candidate: str, behaviour: str, *,
                      timeout: float | None = 5.0) -> SufficientReason:
    """A subset-minimal set of facts of `state` entailing decision(candidate) == behaviour."""
    spec = env.spec
    names = _order(spec, candidate)
    bad = bad_readings(spec, state, names)
    if bad:
        return SufficientReason(None, False, "not computed: the state has bad readings ("
                                + ", ".join(f"{v}: {p}" for v, p in bad.items())
                                + "), so the fail-safe decision is not a function of its facts")
    s = Session(env.encoding("exact"), Deadline(timeout))
    goal = s.not_decision(candidate, behaviour)
    facts = {v: s.fact(v, state[v]) for v in names}
    r = s.check(goal, *facts.values(), model=False)
    if r != UNSAT:
        why = "timed out" if r != SAT else "z3 does not confirm the decision"
        return SufficientReason(None, False, f"not computed: {why}")
    keep = [v for v in names if facts[v].get_id() in s.core_ids]
    minimal, i = True, 0
    while i < len(keep):
        trial = keep[:i] + keep[i + 1:]
        r = s.check(goal, *(facts[v] for v in trial), model=False)
        if r == UNSAT:
            keep = [v for v in trial if facts[v].get_id() in s.core_ids]
        else:
            minimal &= r == SAT
            i += 1
    return SufficientReason({v: state[v] for v in keep}, minimal,
                            "" if minimal else "timed out: sufficient but maybe not minimal")


def _order(spec, candidate: str) -> list[str]:
    """The facts the decision can depend on (variables read along the candidate's chain),
    environment and robot readings first in deletion order, so that the human's
    (actionable) facts stay when there is a choice: they are what a person can act on."""
    read = set()
    for b in spec.chain(candidate):
        read |= set(reads(spec, spec.behaviours[b].requires))
    return sorted((v for v in spec.variables if v in read),
                  key=lambda v: spec.variables[v].actionable)
