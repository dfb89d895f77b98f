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


TICK_NOTE = ("the spec has time: this is the tick relation of the controller with memory - "
             "the memory cells (memory.*) are declared inputs beside the readings, t and their "
             "validity flags (ok:*), and the next memory (next.*) and the decision are defined "
             "outputs; assert |initial| for a first tick")


def is_tick(env) -> bool:
    """Whether `env` exports as a tick relation (its controller keeps memory)."""
    return getattr(env, "temporal", None) is not None


def smtlib(env, *, float_model: bool = False) -> str:
    """The envelope as SMT-LIB2 text (see the module doc); an envelope with time as its
    tick relation (`smtlib_tick`)."""
    if is_tick(env):
        return smtlib_tick(env, float_model=float_model)
    from ..members import for_solvers
    env = for_solvers(env)          # collections: max slots, member i present iff C.count > i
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


def smtlib_tick(env, *, float_model: bool = False) -> str:
    """One tick of a controller with memory as SMT-LIB2: declared inputs are the readings,
    `t`, each one's validity flag `ok:NAME` (a reading the controller cannot use makes the
    constraints that read it violated), the memory cells `memory.CELL` and `candidate`;
    defined outputs are `okt` (the tick's time is usable), `holds.ID`, `permitted.B`,
    `decision_of.B`, `decision`, and `next.CELL`, the memory the next tick reads. `initial` pins the
    memory of a first tick. The same IR as `prove`'s k-induction (temporal/prove.py)."""
    from ..ir import BOOL, conj, const, substitute, var
    from ..ir.passes import decision as _decision
    from ..ir.passes.temporal import MEMORY, OKT, OK_T, TIME
    from ..temporal.prove import Tick, _ok, model_of
    model = model_of(env)            # collections: max slots, member i present iff C.count > i
    mode = "float" if float_model else "exact"
    tick = Tick(model, mode)
    low, spec = tick.low, model.spec
    okt = tick.okt
    fix = {var(OKT, BOOL): okt, var(OK_T, BOOL): _ok(TIME)}
    holds = {cid: substitute(h, fix) for cid, h in tick.holds.items()}
    decision = substitute(tick.decision, fix)
    sc = Script(model.tick, comment=f"certexplain export: envelope {spec.id} {spec.version}, digest "
                                    f"{spec.digest}\n{mode} semantics"
                                    + (" (float64 as the controller computes, rounding included)"
                                       if float_model else " (exact real arithmetic)")
                                    + "\n" + TICK_NOTE
                                    + "\nassert |domain| and your own question, then check-sat")
    sc.declare("candidate", model.btype)
    for name in tick.readings + [TIME]:
        sc.declare(name, model.tick.variables[name].type)
        sc.declare(f"ok:{name}", BOOL)
    cells = model.cells
    for c in cells:
        sc.declare(MEMORY + c.name, c.type)
    sc.name("domain", low.lower(conj([tick.domain, low.domain([MEMORY + c.name for c in cells])])))
    sc.name("initial", low.lower(conj([
        _eq(var(MEMORY + c.name, c.type), const(float(c.initial) if c.type.kind == "real" else c.initial, c.type))
        for c in cells])))
    sc.name("okt", low.lower(okt))
    for cid in spec.constraints:
        sc.name(f"holds.{cid}", low.lower(holds[cid]))
    for b in spec.behaviours:
        sc.name(f"permitted.{b}", low.lower(_decision.permitted(spec, b, holds.__getitem__)))
    for b in spec.behaviours:
        sc.name(f"decision_of.{b}", low.lower(substitute(
            _decision.decision_of(spec, b, tick.holds.__getitem__), fix)))
    sc.name("decision", low.lower(decision))
    full = {**fix, **tick.status, tick.decided: decision}
    for c in cells:
        sc.name(f"next.{c.name}", low.lower(substitute(substitute(tick.update[c.name], full), fix)))
    text = sc.text().replace("(check-sat)\n", "")
    legend = [f"; {t.name}!{i} = {v}" for t in [model.btype] +
              [v.type for v in spec.variables.values() if v.type.kind == "enum"]
              for i, v in enumerate(t.values)]
    head, _, rest = text.partition("(set-logic")
    return head + "; enum values, by constructor:\n" + "\n".join(legend) + "\n(set-logic" + rest


def _eq(a, b):
    from ..ir import cmp
    return cmp("eq", a, b)
