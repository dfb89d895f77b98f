"""`certexplain export SPEC --format smtlib`: an envelope as SMT-LIB2 text for other tools.

The same lowered IR that `prove` and the explanations use (exact reals by default, the
float model of the runtime with `float_model=True`): the state variables and `candidate`
declared, and one named definition for the domain, each constraint (`holds.ID`, with the
runtime's definedness), each behaviour (`permitted.ID`, `decision_of.ID`) and the decision
as a function of the candidate (`decision`). Auxiliaries (square roots, roundings) are
declared with their side conditions asserted; nothing else is asserted, so a user's
script adds `(assert |domain|)` and its own question. z3 and cvc5 both parse it."""
from __future__ import annotations

from ..backends.smtlib import Script
from ..ir.passes import Lowering


def smtlib(env, *, float_model: bool = False) -> str:
    spec = env.spec
    mode = "float" if float_model else "exact"
    low = Lowering(spec, mode)
    sc = Script(spec, comment=f"certexplain export: envelope {spec.id} {spec.version}, digest "
                              f"{spec.digest}\n{mode} semantics"
                              + (" (float64 as the controller computes, rounding included)"
                                 if float_model else " (exact real arithmetic)")
                              + "\nassert |domain| and your own question, then check-sat")
    sc.declare("candidate", low.behaviour_type)
    for name, v in spec.variables.items():              # every variable, read or not
        sc.declare(name, v.type)
    sc.name("domain", low.lower(low.domain()))
    for cid in spec.constraints:
        sc.name(f"holds.{cid}", low.lower(low.holds(cid)))
    for b in spec.behaviours:
        sc.name(f"permitted.{b}", low.lower(low.permitted(b)))
    for b in spec.behaviours:
        sc.name(f"decision_of.{b}", low.lower(low.decision_of(b)))
    sc.name("decision", low.lower(low.decision()))
    text = sc.text().replace("(check-sat)\n", "")
    legend = [f"; {t.name}!{i} = {v}" for t in [low.behaviour_type] +
              [v.type for v in spec.variables.values() if v.type.kind == "enum"]
              for i, v in enumerate(t.values)]
    head, _, rest = text.partition("(set-logic")
    return head + "; enum values, by constructor:\n" + "\n".join(legend) + "\n(set-logic" + rest
