"""`check` over boxes (docs/uncertainty.md): a warning where a declared uncertainty is so
wide that a behaviour, permitted in some exact state, is permitted by no reading at all
(its box always reaches outside the requirement, so the robust controller never chooses it)."""
from __future__ import annotations

from ..solve import SAT, UNSAT, Deadline, Session
from .robust_prove import declared

CHECK = "uncertainty_too_wide"


def too_wide(env, timeout_ms: int = 10000) -> list[tuple[str, str, dict | None, dict]]:
    """(behaviour, message, an exact state that permits it, details) per such behaviour;
    an open question (a timeout) is reported as such, never as a clean bill."""
    spec = env.spec
    widths = declared(spec)
    if not widths:
        return []
    from ..views import BoxView
    view = BoxView(env, widths)
    out = []
    for b, beh in spec.behaviours.items():
        if beh.terminal or not beh.requires:
            continue
        exact = Session(env.encoding("exact"), Deadline(timeout_ms / 1000))
        if exact.check(exact.permitted(b)) != SAT:
            continue                       # unreachable even exactly: check's own finding
        witness = exact.state()
        robust = Session(view.encoding("exact"), Deadline(timeout_ms / 1000))
        r = robust.check(robust.permitted(b))
        if r == SAT:
            continue
        reads = ", ".join(f"{n} ±{w:g}" for n, w in widths.items()
                          if any(n in _vars(spec, c) for c in beh.requires))
        if r == UNSAT:
            reads = reads or "none on its own readings"
            msg = (f"{b} can never be chosen: with the declared uncertainties ({reads}) no "
                   "reading's box lies wholly inside its requirements "
                   f"{', '.join(beh.requires)}, though an exact state permits it")
        else:
            msg = (f"the solver could not decide within {timeout_ms / 1000:g} s whether the declared "
                   f"uncertainties leave {b} possible; nothing is claimed about it")
        out.append((b, msg, witness, {"uncertainties": {n: widths[n] for n in widths},
                                      "decided": r == UNSAT}))
    return out


def _vars(spec, cid: str) -> set:
    from ..ir import variables
    from ..ir.passes import Lowering
    return set(variables(Lowering(spec, "exact").prepare(spec.constraints[cid].holds)))


__all__ = ["CHECK", "too_wide"]
