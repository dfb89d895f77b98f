"""The one place the dialogue calls the explanation engines (certexplain.explain).

Each function returns a plain dict in the contract's keys, so the dialogue's answers are
the engine's answers: why / why-not / what-if / counterfactual, computed with the same
compiled constraints that chose the behaviour, under the same certified P."""
from __future__ import annotations

from ..explain import counterfactual as _counterfactual
from ..explain import what_if as _what_if
from ..explain import why as _why
from ..explain import why_not as _why_not


def _ids(items) -> list[str]:
    return [x["constraint"] if isinstance(x, dict) else x for x in items]


def why(env, state: dict, request: str | None = None, *, sufficient: bool = False) -> dict:
    """Why u_t: binding and active constraint ids, and (if asked) the sufficient reason."""
    j = _why(env, state, request, sufficient=sufficient).to_json()
    return {"behaviour": j["behaviour"], "candidate": j.get("candidate"),
            "binding": _ids(j["binding"]), "active": _ids(j["active"]),
            "sufficient_reason": j.get("sufficient_reason"),
            "sufficient_minimal": j.get("sufficient_reason_minimal"), "text": j.get("text", "")}


def why_not(env, state: dict, behaviour: str, *, cores: bool = True) -> dict:
    """Why not B: violated requirements with margins; with cores, blocking cores and fixable."""
    j = _why_not(env, state, behaviour, cores=cores).to_json()
    return {"behaviour": behaviour, "permitted": j["permitted"],
            "violated": [{"constraint": v["constraint"], "margin": v["margin"]} for v in j["violated"]],
            "blocking_cores": j.get("blocking_cores") or [], "fixable": j.get("fixable"),
            "text": j.get("text", "")}


def counterfactual(env, state: dict, target: str) -> dict:
    """The certified closest state permitting `target` (status optimal/feasible/infeasible/unknown)."""
    return _counterfactual(env, state, target).to_json()


def what_if(env, state: dict, changes: dict, target: str | None = None, request: str | None = None) -> dict:
    """The decision in S' = S with `changes` (same P, same request), and the target's fate there."""
    a = _what_if(env, state, changes, target, request=request)
    return {"decision": a.decision, "target": target, "target_permitted": a.target_permitted,
            "counterfactual": None if a.counterfactual is None else a.counterfactual.to_json()}
