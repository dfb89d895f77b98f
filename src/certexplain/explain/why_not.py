"""Why not B (contrastive): B's violated requirements with margins and thresholds, and its
blocking cores - the minimal sets of requirements no actionable change can satisfy."""
from __future__ import annotations

from .answers import WhyNotAnswer, constraint_fact
from .cores import blocking_cores
from .why import describe


def why_not(env, state: dict, behaviour: str, *, cores: bool = True,
            timeout: float | None = 5.0) -> WhyNotAnswer:
    """Explain why `behaviour` is (or is not) permitted in `state`."""
    env.check_behaviour(behaviour)
    state = env.state(state)
    from .uncertainty import is_robust
    if is_robust(env, state):                    # readings are boxes (explain/uncertainty.py)
        from .uncertainty import robust_why_not
        return robust_why_not(env, state, behaviour, cores=cores, timeout=timeout)
    d = env.decide(state)
    margins = d.margins
    values = env.values(state)
    reqs = [c for c in env.spec.constraints if c in env.spec.behaviours[behaviour].requires]
    violated = [constraint_fact(env, c, values, margins) for c in reqs if not margins[c] >= 0]
    permitted = not violated
    found, complete, fixable = [], True, True
    crowd = {}
    if env.spec.collections:                       # members: on the instance of this state
        from ..members import instance, slot_state, violating
        crowd = {c: ids for c, ids in violating(env, d, values).items() if c in reqs}
    if not permitted:
        if cores and env.spec.collections:
            res = blocking_cores(instance(env, state), slot_state(env, state), behaviour,
                                 timeout=timeout)
            found, complete = res.cores, res.complete
            fixable = False if found else (True if complete else None)
        elif cores:
            res = blocking_cores(env, state, behaviour, timeout=timeout)
            found, complete = res.cores, res.complete
            fixable = False if found else (True if complete else None)
        else:
            found, complete, fixable = None, False, None
    pointer = None
    if not permitted and fixable:
        pointer = {"target": behaviour,
                   "command": f"certexplain counterfactual SPEC --state FILE --target {behaviour}",
                   "python": f"env.counterfactual(state, {behaviour!r})"}
    text = _text(behaviour, d.behaviour, permitted, violated, found, fixable)
    return WhyNotAnswer(behaviour, d.behaviour, permitted, violated, found, complete, fixable, text,
                        pointer, d.input_errors, members=crowd)


def _text(b, decision, permitted, violated, cores, fixable) -> str:
    if permitted:
        now = "and it is what I am doing" if decision == b else f"(I am doing {decision} because of the request or policy)"
        return f"{b} is permitted here {now}."
    parts = []
    for f in violated:
        th = ", ".join(f"{k} = {v}" for k, v in f.thresholds.items())
        parts.append(f"{f.id} ({describe(f)}" + (f"; certified {th}" if th else "") + ")")
    text = f"{b} is not permitted: " + "; ".join(parts) + "."
    if fixable:
        text += " Moving or acting differently can fix this (ask for the counterfactual)."
    elif fixable is False:
        blocked = " and ".join("{" + ", ".join(c) + "}" for c in cores)
        text += f" No change you can make fixes it: blocked by {blocked}."
    return text
