"""Sufficient reasons: a subset-minimal set of a state's facts (variable = value) such that
every state in the declared domain agreeing on them gets the same decision for the same
candidate (a prime-implicant explanation, proved with z3, never sampled).

Deletion over assumption literals `fact!v -> v == value`: a fact is dropped when the rest
still entail the decision (unsat of `decision != u`), and every unsat answer trims the
set to z3's unsat core at once, so most irrelevant facts go in the first check. Facts
about variables that no constraint on the candidate's chain reads are dropped without a
check (the decision term does not mention them)."""
from __future__ import annotations

from dataclasses import dataclass

import z3

from .context import Context, Deadline, check


@dataclass
class SufficientReason:
    facts: dict[str, object] | None     # None when it could not be computed (see note)
    minimal: bool                       # every fact proved necessary
    note: str = ""


def sufficient_reason(env, state: dict, candidate: str, behaviour: str, *,
                      timeout: float | None = 5.0) -> SufficientReason:
    """A subset-minimal set of facts of `state` entailing decision(candidate) == behaviour."""
    ctx = Context.of(env)
    names = _order(ctx, candidate)
    bad = ctx.bad_readings(state, names)
    if bad:
        return SufficientReason(None, False, "not computed: the state has bad readings ("
                                + ", ".join(f"{v}: {p}" for v, p in bad.items())
                                + "), so the fail-safe decision is not a function of its facts")
    s = ctx.solver
    deadline = Deadline(timeout)
    goal = ctx.not_decision[candidate, behaviour]
    facts = {v: z3.Bool(f"fact!{v}") for v in names}
    s.push()
    try:
        for v in names:
            s.add(z3.Implies(facts[v], ctx.enc.vars[v] == ctx.enc.value(v, state[v])))
        r = check(s, deadline, goal, *facts.values())
        if r != z3.unsat:
            why = "timed out" if r == z3.unknown else "z3 does not confirm the decision"
            return SufficientReason(None, False, f"not computed: {why}")
        keep = _trim(s, names, facts)
        minimal, i = True, 0
        while i < len(keep):
            trial = keep[:i] + keep[i + 1:]
            r = check(s, deadline, goal, *(facts[v] for v in trial))
            if r == z3.unsat:
                keep = _trim(s, trial, facts)
            else:
                minimal &= r == z3.sat
                i += 1
    finally:
        s.pop()
    return SufficientReason({v: state[v] for v in keep}, minimal,
                            "" if minimal else "timed out: sufficient but maybe not minimal")


def _trim(s, names, facts) -> list[str]:
    core = {str(x) for x in s.unsat_core()}
    return [v for v in names if f"fact!{v}" in core]


def _order(ctx: Context, candidate: str) -> list[str]:
    """The facts the decision can depend on (variables read along the candidate's chain),
    environment and robot readings first in deletion order, so that the human's
    (actionable) facts stay when there is a choice: they are what a person can act on."""
    read = set()
    for b in ctx.spec.chain(candidate):
        read |= set(ctx.reads(ctx.spec.behaviours[b].requires))
    return sorted((v for v in ctx.spec.variables if v in read),
                  key=lambda v: ctx.spec.variables[v].actionable)
