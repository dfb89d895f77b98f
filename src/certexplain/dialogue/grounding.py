"""The one place the dialogue calls the explanation engines (certexplain.explain).

Each function returns a plain dict in the contract's keys, so the dialogue's answers
are the engine's answers. While an engine is not installed, a fallback computes the
same quantities from `env.decide` / `env.margins` (why, why-not, what-if) and a plain
z3 feasibility query (counterfactual, reported `feasible`, never `optimal`)."""
from __future__ import annotations

import importlib
from fractions import Fraction


def _engine(name: str):
    try:
        return getattr(importlib.import_module(f"certexplain.explain.{name}"), name)
    except (ImportError, AttributeError):
        return None


def _ids(items) -> list[str]:
    return [x["constraint"] if isinstance(x, dict) else x for x in items]


def why(env, state: dict, request: str | None = None, *, sufficient: bool = False) -> dict:
    """Why u_t: binding and active constraint ids, and (if asked) the sufficient reason."""
    fn = _engine("why")
    if fn is not None:
        j = fn(env, state, request, sufficient=sufficient).to_json()
        return {"behaviour": j["behaviour"], "candidate": j.get("candidate"),
                "binding": _ids(j["binding"]), "active": _ids(j["active"]),
                "sufficient_reason": j.get("sufficient_reason"),
                "sufficient_minimal": j.get("sufficient_reason_minimal"), "text": j.get("text", ""),
                "engine": "explain"}
    d = env.decide(state, request=request)
    reason = None
    if sufficient:
        reads = sorted({v for c in (d.active or d.binding) for v in env.spec.constraints[c].variables})
        reason = {v: d.state.get(v) for v in reads}
    return {"behaviour": d.behaviour, "candidate": d.candidate, "binding": list(d.binding),
            "active": list(d.active), "sufficient_reason": reason, "sufficient_minimal": False,
            "text": "", "engine": "fallback"}


def why_not(env, state: dict, behaviour: str, *, cores: bool = True) -> dict:
    """Why not B: violated requirements with margins, blocking cores, fixable."""
    fn = _engine("why_not")
    if fn is not None:
        j = fn(env, state, behaviour, cores=cores).to_json()
        return {"behaviour": behaviour, "permitted": j["permitted"],
                "violated": [{"constraint": v["constraint"], "margin": v["margin"]} for v in j["violated"]],
                "blocking_cores": j.get("blocking_cores") or [], "fixable": j.get("fixable"),
                "text": j.get("text", ""), "engine": "explain"}
    env.check_behaviour(behaviour)
    m = env.margins(state)
    violated = [{"constraint": c, "margin": m[c]} for c in env.spec.constraints
                if c in env.spec.behaviours[behaviour].requires and not m[c] >= 0]
    fixable = None
    if violated and cores:
        fixable = counterfactual(env, state, behaviour)["status"] in ("optimal", "feasible")
    return {"behaviour": behaviour, "permitted": not violated, "violated": violated,
            "blocking_cores": [] if fixable in (True, None) else [[v["constraint"] for v in violated]],
            "fixable": (True if not violated else fixable), "text": "", "engine": "fallback"}


def counterfactual(env, state: dict, target: str) -> dict:
    """The closest state permitting `target` (engine), or any such state (fallback)."""
    fn = _engine("counterfactual")
    if fn is not None:
        j = fn(env, state, target).to_json()
        j["engine"] = "explain"
        return j
    import z3
    enc = env.z3
    spec = env.spec
    fixed = [v for v, var in spec.variables.items() if not var.actionable]
    s = z3.Solver()
    s.set("timeout", 5000)
    s.add(*enc.axioms, *enc.domain(), *enc.pin(state, fixed), enc.permitted(target))
    res = s.check()
    if res != z3.sat:
        return {"status": "infeasible" if res == z3.unsat else "unknown", "cost": None,
                "changes": {}, "state": None, "lower_bound": None, "blocking_cores": [],
                "alternatives": [], "engine": "fallback"}
    model = s.model()
    new = dict(state)
    for v in spec.variables:
        if v not in fixed:
            x = enc.read(model, v)
            new[v] = float(x) if isinstance(x, Fraction) else x
    ok = env.permitted(target, new)
    changes = {v: {"from": state.get(v), "to": new[v]} for v in spec.variables if new[v] != state.get(v)}
    return {"status": "feasible" if ok else "unknown", "cost": None, "changes": changes,
            "state": new if ok else None, "lower_bound": None, "blocking_cores": [],
            "alternatives": [], "engine": "fallback"}


def what_if(env, state: dict, changes: dict, target: str | None = None, request: str | None = None) -> dict:
    """The decision in S' = S with `changes` (same P), and the target's fate there.

    The decision is `env.decide(S', request)`: the same controller, the same candidate."""
    for k in changes:
        if k.startswith("P."):
            from ..errors import QueryError
            raise QueryError(f"{k} is a certified parameter: a what-if cannot change P")
    hypo = env.state({**state, **changes})
    d = env.decide(hypo, request=request)
    out = {"decision": d, "target": target, "target_permitted": None, "counterfactual": None}
    if target is not None:
        td = env.decide(hypo, request=target)
        out["target_permitted"] = td.behaviour == target
        out["target_decision"] = td
        if td.behaviour != target:
            out["counterfactual"] = counterfactual(env, hypo, target)
    return out
