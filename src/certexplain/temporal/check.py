"""`check` for envelopes with time (docs/time.md, "check").

The single-tick checks run on the tick spec (temporal/model.py): readings, t and the
memory free, so what they find impossible (a constraint that can never hold, a behaviour
never permitted) is impossible at every tick of every run; a witness is one tick (its
readings, t and memory), which a run may need a history to reach. Then the checks only
runs can answer:

  property_violated     a run from the initial memory that breaks a claim (bounded search;
                        `prove` proves claims), replayed by the runtime
  dwell_exceeds_window  a behaviour requires held_for(C1, T1) and within(C2, T2) (or
                        earlier(C2, T2)) with T1 > T2, where C1 and C2 cannot hold at the
                        same tick: once C1 has held T1 s, C2 is T1 - T2 s out of the
                        window - never permitted
  never_resumed         a behaviour with a requirement over time that, once the controller
                        has chosen anything else, is never chosen again (k-induction)"""
from __future__ import annotations

import time
from dataclasses import replace

from ..envelope import Envelope
from ..ir import Node, cmp, conj, neg_bool, var
from ..ir.passes.temporal import MEMORY, PREVIOUS, durations
from ..verify.check import ERROR, CheckReport, Finding, check as check_one
from .model import TemporalModel
from .prove import K_MAX, Temporal, model_of, script

BMC_TICKS = 8


def check(env, *, timeout_ms: int = 10000, incremental: bool = True, progress=None) -> CheckReport:
    t0 = time.perf_counter()
    model = model_of(env)
    tick_env = Envelope(replace(model.tick, properties=[]))
    report = check_one(tick_env, timeout_ms=timeout_ms, incremental=incremental, progress=progress)
    report.findings = [f for f in report.findings if f.check != "unused_constraint"
                       or not f.subject.startswith("~")]
    for f in report.findings:
        if f.witness:
            f.witness = _tick_state(env, f.witness)
    found = []
    found += _dwell(model, tick_env, timeout_ms)
    found += _properties(model, env, timeout_ms)
    blocked = {f.subject for f in report.findings + found
               if f.check in ("unreachable_behaviour", "dwell_exceeds_window")}
    found += _never_resumed(model, env, timeout_ms, blocked)
    from ..verify.locate import locate_findings
    locate_findings(model.spec, found)
    report.findings = sorted(report.findings + found, key=lambda f: {"error": 0, "warning": 1}.get(f.severity, 2))
    report.envelope, report.version, report.digest = env.id, env.version, env.digest
    report.seconds = time.perf_counter() - t0
    return report


def _tick_state(env, w: dict) -> dict:
    """A tick spec's witness as a state file of the envelope: readings, t and memory."""
    from ..ir.passes.temporal import MEMORY
    out = {k: v for k, v in w.items() if k in env.spec.variables}
    if "t" in w:
        out["t"] = w["t"]
    memory = {k[len(MEMORY):]: v for k, v in w.items() if k.startswith(MEMORY)}
    if memory:
        out["memory"] = memory
    return out


def _positive(node: Node, ops: set) -> list[Node]:
    """The temporal operators that are conjuncts of a condition (it needs them to hold)."""
    out, stack = [], [node]
    while stack:
        n = stack.pop()
        if n.op == "and":
            stack.extend(n.args)
        elif n.op in ops:
            out.append(n)
    return out


def _dwell(model: TemporalModel, tick_env, timeout_ms: int) -> list[Finding]:
    from ..solve import UNSAT, Deadline, Session
    spec = model.spec
    params = {p.name: p.value for p in spec.parameters.values()}
    low = tick_env.lowering("exact")
    out = []
    for b, beh in spec.behaviours.items():
        held, within = [], []
        for cid in beh.requires:
            h = spec.constraints[cid].holds
            held += [(cid, n) for n in _positive(h, {"held_for"})]
            within += [(cid, n) for n in _positive(h, {"within", "earlier"})]
        for c1, h in held:
            for c2, w in within:
                t1 = dict(durations(h, params))[h]
                t2 = dict(durations(w, params))[w]
                if t1 is None or t2 is None or not t1 > t2:
                    continue
                s = Session(tick_env.encoding("exact"), Deadline(timeout_ms / 1000))
                both = conj([low.condition(model.rewrite(h.args[0])),
                             low.condition(model.rewrite(w.args[0]))])
                if s.check(facts=[s.prepared(both)]) == UNSAT:
                    out.append(Finding("dwell_exceeds_window", ERROR, b,
                                       f"{b} requires {c1}: `{h.args[0]}` to have held for {t1:g} s "
                                       f"and {c2}: `{w.args[0]}` to have held within the last "
                                       f"{t2:g} s, but the two never hold together: once the "
                                       f"first has held {t1:g} s the second is out of its "
                                       f"{t2:g} s window, so {b} is never permitted",
                                       None, {"constraints": [c1, c2], "dwell": t1, "window": t2}))
    return out


def _properties(model, env, timeout_ms: int) -> list[Finding]:
    """A bounded search (BMC_TICKS ticks from the initial memory) for runs that break a claim."""
    from ..verify.solvers import run as run_solvers
    from .prove import obligation_parts
    _, parts = obligation_parts(env)
    out = []
    for oid, kind, text, claim_of, claim in parts:
        if kind != "property":
            continue
        # one question: a base case of k ticks asks for a violation at any of them, so the
        # longest run covers every shorter one; asked in exact reals (fast), and a run found
        # counts only once the runtime replays it to the violation
        for k in (_bmc_ticks(model),):
            base = script(env, model, claim_of, k, f"{model.spec.id}: check {oid}", ("base",),
                          mode="exact")
            r = run_solvers(("z3",), base, timeout_ms)["z3"]
            if r.result == "sat":
                ce = Temporal(model, claim_of, claim, k, env).confirm(r.model or {})
                if ce is None:                 # a run away from float rounding's edges
                    nice = script(env, model, claim_of, k, f"{model.spec.id}: check {oid}",
                                  ("base",), mode="exact", nice=True)
                    rn = run_solvers(("z3",), nice, timeout_ms)["z3"]
                    if rn.result == "sat":
                        ce = Temporal(model, claim_of, claim, k, env).confirm(rn.model or {})
                if ce is not None:
                    last = ce["run"][-1]
                    out.append(Finding("property_violated", ERROR, oid,
                                       f"the claim `{text}` fails at the tick t = {last['t']} of a run "
                                       f"of {ce['ticks']} ticks (with request {last['request']} the "
                                       f"controller decides {last['decision']})",
                                       {**last["state"], "t": last["t"]},
                                       {"run": ce["run"], "candidate": last["request"],
                                        "decision": last["decision"]}))
                break
            if r.result != "unsat":
                break
    return out


def _bmc_ticks(model) -> int:
    """Ticks enough for the longest timer to run out at the fastest tick rate (at most 8)."""
    import math
    params = {p.name: p.value for p in model.spec.parameters.values()}
    longest = max([v or 0.0 for op in model.operators for _, v in durations(op.node, params)], default=0.0)
    ratio = longest / model.dt[0]            # inf for a dt as small as 5e-324
    return max(2, math.ceil(ratio) + 2 if ratio < BMC_TICKS else BMC_TICKS)


def _never_resumed(model, env, timeout_ms: int, blocked=frozenset()) -> list[Finding]:
    """Behaviours with a requirement over time that are never chosen again once left."""
    from ..verify.solvers import run as run_solvers
    spec = model.spec
    timed = model.timed
    out = []
    if PREVIOUS not in {c.name for c in model.lowering.cells(claims=True)}:
        model = TemporalModel(_with_previous(spec))
    started = var(MEMORY + "clock.started", model.tick.variables[MEMORY + "clock.started"].type)
    prev = var(MEMORY + PREVIOUS, model.btype)
    for b, beh in spec.behaviours.items():
        if beh.terminal or b in blocked or not any(c in timed for c in beh.requires):
            continue
        bn = Node("const", (), b, model.btype)

        def claim_of(tick, bn=bn):
            dec = tick.decided
            return neg_bool(conj([started, cmp("ne", prev, bn), cmp("eq", dec, bn)]))

        for k in range(1, K_MAX + 1):
            # each case asked in exact reals first (fast; a run there means no finding), and
            # only what is unsatisfiable there is asked again in the float model
            fast = script(env, model, claim_of, k, f"{spec.id}: check never_resumed {b}", ("base",),
                          mode="exact")
            if run_solvers(("z3",), fast, timeout_ms)["z3"].result != "unsat":
                break                                   # resumed (or not decided): no finding
            base = script(env, model, claim_of, k, f"{spec.id}: check never_resumed {b}", ("base",))
            if run_solvers(("z3",), base, timeout_ms)["z3"].result != "unsat":
                break
            exact = script(env, model, claim_of, k, f"{spec.id}: check never_resumed {b}", ("step",),
                           mode="exact")
            if run_solvers(("z3",), exact, timeout_ms)["z3"].result == "sat":
                continue            # not inductive at k even in exact reals: no finding here
            step = script(env, model, claim_of, k, f"{spec.id}: check never_resumed {b}", ("step",))
            rs = run_solvers(("z3", "cvc5"), step, timeout_ms)
            if all(r.result == "unsat" for r in rs.values()):
                out.append(Finding("never_resumed", ERROR, b,
                                   f"once the controller has chosen anything but {b}, it never "
                                   f"chooses {b} again (proved by {k}-induction over runs): "
                                   f"{', '.join(c for c in beh.requires if c in timed)} can never "
                                   f"hold again after {b} is left", None, {"depth": k}))
                break
            if any(r.result == "unknown" for r in rs.values()):
                break
    return out


def _with_previous(spec):
    """The spec with an internal claim reading previous_decision (so that its cell exists)."""
    from ..ir import parse, Scope
    from ..spec import Property
    from ..ir.passes.decision import behaviour_type
    bt = behaviour_type(spec)
    node = parse("previous_decision == previous_decision",
                 Scope({}, {}, extras={"previous_decision": bt}))
    return replace(spec, properties=list(spec.properties) + [Property("~previous", node, "")])


__all__ = ["check"]
