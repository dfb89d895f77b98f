"""Why (causal): the constraint(s) in C_t that directly triggered u_t, the rest of C_t, the
thresholds and margins involved, and a z3-proved sufficient reason."""
from __future__ import annotations

from .answers import ConstraintFact, WhyAnswer, constraint_fact
from .sufficient import sufficient_reason


def why(env, state: dict, request: str | None = None, *, sufficient: bool = True,
        timeout: float | None = 5.0) -> WhyAnswer:
    """Explain the decision in `state` (for `request`, else the nominal candidate)."""
    state = env.state(state)
    from .uncertainty import is_robust
    if is_robust(env, state):                    # readings are boxes (explain/uncertainty.py)
        from .uncertainty import robust_why
        return robust_why(env, state, request, sufficient=sufficient, timeout=timeout)
    d = env.decide(state, request=request)
    values = env.values(state)
    margins = d.margins
    facts = {c: constraint_fact(env, c, values, margins) for c in env.spec.constraints}
    binding = [facts[c] for c in d.binding]
    active = [facts[c] for c in d.active]
    reason, minimal, note = None, False, "not requested"
    crowd = {}
    if env.spec.collections:                       # members: on the instance of this state
        from ..members import instance, slot_state, violating
        crowd = violating(env, d, values)
    if sufficient:
        if env.spec.collections:
            r = sufficient_reason(instance(env, state), slot_state(env, state), d.candidate,
                                  d.behaviour, timeout=timeout)
            if r.facts is not None:
                r.note = r.note or "for the members present"
        else:
            r = sufficient_reason(env, state, d.candidate, d.behaviour, timeout=timeout)
        reason, minimal, note = r.facts, r.minimal, r.note
    text = _text(env, d, binding, values, margins)
    if reason:
        given = ", ".join(f"{k} = {_exact(v)}" for k, v in reason.items())
        text += f" Proved: every state with {given} gets the same decision."
        if crowd or env.spec.collections:
            text = text[:-1] + " (with the same members present)."
    return WhyAnswer(d.behaviour, d.candidate, request, binding, active, reason, minimal, text,
                     d.input_errors, note, constraints=facts, members=crowd)


def previous(env, candidate: str, behaviour: str) -> str | None:
    """The behaviour just before `behaviour` on the candidate's fallback chain."""
    chain = env.spec.chain(candidate)
    if behaviour in chain:
        i = chain.index(behaviour)
        return chain[i - 1] if i else None
    return chain[-1] if chain else None


def describe(f: ConstraintFact) -> str:
    """'<says> [facts]' for one constraint; the facts are its `about` entries."""
    extra = [f"{k} = {_show(v)}" for k, v in f.about.items() if v is not None]
    return f.says + (f" ({', '.join(extra)})" if extra else "")


def _show(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _exact(v) -> str:
    """A proved fact exactly as proved (repr round-trips float64), not a rounded display."""
    return repr(v) if isinstance(v, float) else str(v)


def _text(env, d, binding, values, margins) -> str:
    if d.behaviour == d.candidate:
        req = env.spec.behaviours[d.behaviour].requires
        kind = "requested" if d.request is not None else "nominal"
        if not req:
            return f"{d.behaviour} is the {kind} behaviour and requires nothing."
        held = "; ".join(constraint_fact(env, c, values, margins).says for c in req)
        return f"{d.behaviour} is the {kind} behaviour and everything it requires holds: {held}."
    prev = previous(env, d.candidate, d.behaviour)
    causes = "; and ".join(f"{f.id} does not hold: {describe(f)}" for f in binding)
    if d.input_errors:
        causes += " (bad readings: " + ", ".join(
            f"{e.get('variable') or e.get('constraint')}: {e['problem']}" for e in d.input_errors) + ")"
    return f"{d.behaviour} instead of {prev} because {causes}."
