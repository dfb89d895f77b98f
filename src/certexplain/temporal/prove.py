"""`prove` for envelopes with time: claims over every run of the controller, by k-induction
over its memory, in the float model of the runtime (docs/time.md, "Proofs").

One tick is the tick spec (temporal/model.py) lowered once; a run is k copies of it, tick
i's variables renamed `name@b<i>` (base case) or `name@s<i>` (step case). Each tick reads
its readings (each with a validity flag `ok:<var>`: a bad reading makes every constraint
that reads it violated, as in the runtime), its time t (valid or not, and usable only if
the interval since the last tick is in [time] dt), the candidate, and the memory; the next
memory is the update (ir/passes/temporal.py) as equalities. A claim is required at every
tick where the readings it reads are valid (and, if it reads the state over time, the
tick's time is usable); with it, the memory lemmas (canonical cells, recorded times before
the clock) are proved too.

  base(k)  a run from the initial memory whose claim fails at some tick < k
  step(k)  k+1 ticks from any memory with the lemmas, the claim holding at the first k
           and failing at the last
`proved` at the first k (1..K_MAX) where both are unsat, for z3 and cvc5, on one script
asserting base(k) or step(k) (the certificate, with its k recorded); `refuted` with a
counterexample run (a list of states with t and the request) that the runtime replays to
the same verdict; otherwise `unknown`."""
from __future__ import annotations

from dataclasses import dataclass

from ..backends.smtlib import Script
from ..ir import BOOL, REAL, Node, cmp, conj, const, disj, implies, neg_bool, substitute, var, variables
from ..ir.passes import Lowering
from ..ir.passes import decision as _decision
from ..ir.passes.temporal import MEMORY, OKT, OK_T, PREVIOUS, TIME, uses_time
from .model import TemporalModel
from .runtime import compile_step

K_MAX = 6
TERMINAL = "builtin.terminal-always-permitted"


def model_of(env) -> TemporalModel:
    """The temporal model proofs and checks reason over: with collections, over every member
    count 0..max (member slots and counts as readings, as for a memoryless spec)."""
    model = getattr(env, "temporal", None)
    spec = model.spec if model is not None else env.spec
    if spec.collections and spec.layout is None:
        cached = getattr(env, "_slot_model", None)
        if cached is None:
            from ..members import instance_spec, slots_layout
            cached = TemporalModel(instance_spec(spec, slots_layout(spec)))
            env._slot_model = cached
        return cached
    return model or TemporalModel(env.spec)


def _ok(name: str) -> Node:
    return var(f"ok:{name}", BOOL)


class Tick:
    """One tick of the controller (and the claims' monitor) as prepared IR templates."""

    def __init__(self, model: TemporalModel, mode: str = "float"):
        self.model = model
        spec = self.spec = model.tick
        low = self.low = Lowering(spec, mode)
        T = model.lowering
        self.readings = list(model.spec.variables)
        self.inputs = set(self.readings) | {TIME}
        self.cells = T.cells(claims=True)
        self.holds = {cid: conj(self.oks(c.holds) + [low.holds(cid)])
                      for cid, c in spec.constraints.items()}
        self.candidate = var("candidate", model.btype)
        self.decided = var("decision", model.btype)
        self.decision = _decision.decision(spec, self.candidate, self.holds.__getitem__)
        self.okt = conj([_ok(TIME), low.prepare(T.okt_ir())])
        status: dict[Node, Node] = {}
        for op in T.operators:
            a = op.argument
            if op.kind == "rate":
                x = low.prepare(a)
                status[op.status("x")] = x
                status[op.status("xk")] = conj(self.oks(a) + [low.defined(x)])
            else:
                status[op.status("kt")] = conj(self.oks(a) + [low.condition(a)])
                status[op.status("ku")] = neg_bool(conj(self.oks(a) + [low.defined(low.margin(a))]))
        self.status = status
        self.update = {name: low.prepare(u) for name, u in T.update(claims=True).items()}
        self.lemmas = low.prepare(T.lemmas(claims=True))
        self.domain = low.domain(self.readings + [TIME])
        self.memory_domain = low.domain([MEMORY + c.name for c in self.cells])
        self.initial = {MEMORY + c.name: c.initial for c in self.cells}

    def oks(self, node: Node) -> list[Node]:
        """The validity flags of the readings (and t) a node reads."""
        return [_ok(v) for v in sorted(variables(node)) if v in self.inputs]

    def claim(self, claim: Node) -> Node:
        """The claim as required at a tick: where its readings are valid (and its time
        usable, if it reads the state over time)."""
        cond = self.low.condition(claim, lazy=True)
        app = self.oks(claim)
        if TIME in variables(claim):
            app.append(var(OKT, BOOL))
        return implies(conj(app), cond)

    def unroll(self, claim: Node, n: int, tag: str, free_start: bool) -> tuple[list[Node], list[Node]]:
        """(definitions and domains of an n-tick run, the claim-and-lemmas at each tick)."""
        defs, props = [], []
        mem = {}
        for c in self.cells:
            name = MEMORY + c.name
            if free_start:
                mem[name] = var(f"{name}@{tag}0", c.type)
            else:
                mem[name] = const(c.initial, c.type) if c.type.kind != "real" else const(float(c.initial))
        if free_start:
            d = self.memory_domain
            defs.append(substitute(d, {var(k, v.type): v for k, v in mem.items()}))
        for i in range(n):
            base = {var(r, self.spec.variables[r].type): var(f"{r}@{tag}{i}", self.spec.variables[r].type)
                    for r in self.readings + [TIME]}
            base.update({_ok(r): var(f"ok:{r}@{tag}{i}", BOOL) for r in self.readings + [TIME]})
            base[var(OK_T, BOOL)] = base[_ok(TIME)]
            base[self.candidate] = var(f"candidate@{tag}{i}", self.model.btype)
            base.update({var(k, v.type): v for k, v in mem.items()})
            okt = substitute(self.okt, base)
            base[var(OKT, BOOL)] = okt
            dec = var(f"decision@{tag}{i}", self.model.btype)
            defs.append(substitute(self.domain, base))
            defs.append(cmp("eq", dec, substitute(self.decision, base)))
            base[self.decided] = dec
            st = {k: substitute(v, base) for k, v in self.status.items()}
            props.append(conj([substitute(self.claim(claim), base), substitute(self.lemmas, base)]))
            if i + 1 < n:
                full = {**base, **st}
                nxt = {}
                for c in self.cells:
                    name = MEMORY + c.name
                    v = var(f"{name}@{tag}{i + 1}", c.type)
                    defs.append(cmp("eq", v, substitute(self.update[c.name], full)))
                    nxt[name] = v
                mem = nxt
        return defs, props


def base_case(tick: Tick, claim: Node, k: int) -> tuple[list[Node], Node]:
    defs, props = tick.unroll(claim, k, "b", False)
    return defs, disj([neg_bool(p) for p in props])


def step_case(tick: Tick, claim: Node, k: int) -> tuple[list[Node], Node]:
    defs, props = tick.unroll(claim, k + 1, "s", True)
    return defs, conj(props[:-1] + [neg_bool(props[-1])])


NICE = 1e-3          # a "nice" run's tick intervals keep this relative distance from dt's ends


def nice_run(tick: Tick, k: int, tag: str = "b") -> list[Node]:
    """A base-case run whose readings are all valid and whose tick intervals lie well inside
    [time] dt: a run the runtime replays without float rounding deciding it (asked when the
    solver's first run, at the edges of what rounding allows, does not replay)."""
    lo, hi = tick.model.dt
    out = []
    for i in range(k):
        out += [var(f"ok:{r}@{tag}{i}", BOOL) for r in tick.readings + [TIME]]
        if i:
            gap = Node("sub", (var(f"{TIME}@{tag}{i}", REAL), var(f"{TIME}@{tag}{i - 1}", REAL)),
                       None, REAL)
            out.append(cmp("ge", gap, const(lo * (1 + NICE))))
            if hi != float("inf"):
                out.append(cmp("le", gap, const(hi * (1 - NICE))))
    return out


def script(env, model: TemporalModel, claim_of, k: int, comment: str, parts=("base", "step"),
           mode: str = "float", nice: bool = False) -> str:
    """One SMT-LIB2 script: base(k) or step(k) (or just one of them), in the float model (what
    a proof needs) or in exact reals (`check`'s search for runs the runtime then replays);
    `nice`: the base case's run has valid readings and intervals well inside dt."""
    tick = Tick(model, mode)
    claim = claim_of(tick)
    defs, viol = [], []
    if "base" in parts:
        d, v = base_case(tick, claim, k)
        defs += d + (nice_run(tick, k) if nice else [])
        viol.append(v)
    if "step" in parts:
        d, v = step_case(tick, claim, k)
        defs += d
        viol.append(v)
    sc = Script(model.tick, comment=comment)
    sc.add(tick.low.lower(conj(defs + [disj(viol)])))
    return sc.text()


# claims ----------------------------------------------------------------------------------
def property_claim(p):
    def claim_of(tick: Tick) -> Node:
        return next(q.claim for q in tick.spec.properties if q.id == p.id)
    return claim_of


def terminal_claim(spec):
    def claim_of(tick: Tick) -> Node:
        return conj([tick.spec.constraints[c].holds for c in spec.behaviours[spec.terminal].requires])
    return claim_of


# counterexample runs -----------------------------------------------------------------------
def run_from_model(model: TemporalModel, values: dict, k: int, tag: str = "b") -> list[dict]:
    """The ticks of a base-case model: each state (readings, t; an invalid one null) and
    its request (the candidate)."""
    sc = Script(model.tick)
    out = []
    for i in range(k):
        state = {}
        for r in list(model.spec.variables) + [TIME]:
            v = model.tick.variables[r]
            ok = values.get(f"ok:{r}@{tag}{i}")
            val = sc.decode(values, v.type, f"{r}@{tag}{i}")
            if ok is False:
                state[r] = None
                continue
            if val is None:
                val = v.range[0] if v.range is not None else (v.type.values[0] if v.type.kind == "enum" else False)
            state[r] = float(val) if v.type.kind == "real" else int(val) if v.type.kind == "int" else val
        c = sc.decode(values, model.btype, f"candidate@{tag}{i}") or model.spec.nominal
        out.append({"state": state, "request": c})
    return out


class Monitor:
    """Replays runs with the runtime: the controller's generated step with the claims'
    operators and verdicts (temporal/runtime.py)."""

    def __init__(self, env, model: TemporalModel, claims: list[Node]):
        self.env, self.model = env, model
        low = Lowering(model.tick, "exact")
        self.fn, _ = compile_step(model, low, claims=tuple(low.prepare(c) for c in claims))
        self.cells = model.lowering.cells(claims=True)
        self.previous = model.lowering.previous is not None

    def replay(self, run: list[dict]) -> list[dict]:
        """Per tick: behaviour and each claim's verdict (None: not applicable)."""
        M = tuple(c.initial for c in self.cells)
        out = []
        for tk in run:
            s = {k: v for k, v in tk["state"].items() if v is not None}
            cand = tk.get("request") or self.env.spec.nominal
            m, bad, okt, _, _ = self.fn(s, M, None, cand)
            b, _, _ = (self.env._chains.get(cand) or self.env._chain(cand))(m)
            _, _, _, nxt, verdicts = self.fn(s, M, b, cand)
            M = nxt + (b,) if self.previous else nxt
            out.append({"t": s.get("t"), "behaviour": b, "verdicts": verdicts, "okt": okt})
        return out


@dataclass
class Temporal:
    """What a temporal obligation needs beyond its text: the claim and its depth."""
    model: TemporalModel
    claim_of: object
    claim: Node                       # the claim as the monitor evaluates it (tick spec IR)
    depth: int
    env: object

    def confirm(self, values: dict) -> dict | None:
        """A solver model of the base case -> a counterexample run the runtime confirms.
        The solver's times are exact rationals at the edges of what float rounding allows;
        when the run they give does not replay, the same run is tried on float schedules
        with the same kinds of intervals (usable, repeated, too short, too long)."""
        monitor = Monitor(self.env, self.model, [self.claim])
        for k in range(1, self.depth + 1):
            run = run_from_model(self.model, values, k)
            for sched in schedules(self.model, run):
                rep = monitor.replay(sched)
                if rep and rep[-1]["verdicts"][0] is False:
                    return {"run": [{"t": tk["state"].get(TIME),
                                     "state": _members_listed(self.model.spec, {
                                         x: y for x, y in tk["state"].items() if x != TIME}),
                                     "request": tk["request"], "decision": r["behaviour"]}
                                    for tk, r in zip(sched, rep)],
                            "ticks": len(sched)}
        return None


def _members_positional(spec, state: dict) -> dict:
    """A recorded state with member lists (as `_members_listed` writes it) in the slot
    model's variables (member slots and counts): the inverse, for the replay."""
    if spec.layout is None or not any(isinstance(state.get(c), list) for c in spec.collections):
        return state
    from types import SimpleNamespace
    from ..members import positional
    rest = {k: v for k, v in state.items() if k not in spec.collections}
    return {**rest, **positional(SimpleNamespace(spec=spec), state)}


def _members_listed(spec, state: dict) -> dict:
    """A state of the slot model (member slots and counts) with member lists, as users and
    `ctl.step` write it."""
    if spec.layout is None:
        return state
    from ..members import listed
    return listed(spec, state)


def schedules(model: TemporalModel, run: list[dict]):
    """The run as decoded, then on the solver's own intervals moved onto floats the runtime
    accepts (_edges), then with its times rebuilt on float schedules: each interval keeps its
    kind (in dt, not after the last time, shorter or longer than dt)."""
    yield run
    lo, hi = model.dt
    T = model.lowering
    kinds, last = [], None
    for tk in run:
        t = tk["state"].get(TIME)
        if t is None:
            kinds.append(None)
            continue
        if last is None:
            kinds.append("first")
            last = t
            continue
        d = t - last
        slack = 1e-9 * hi                     # the solver's exact times sit on the jitter edges
        kinds.append("same" if d <= 0 else "short" if d < T.lo - slack else
                     "long" if d > T.hi + slack else d)
        if d > 0:
            last = t
    yield _edges(run, kinds, T)
    for delta in dict.fromkeys([None, lo, hi, (lo + hi) / 2]):
        out, cur, t0 = [], None, 0.0
        for tk, kind in zip(run, kinds):
            if kind is None:
                t = None
            elif kind == "first":
                t = cur = t0
            elif kind == "same":
                t = cur
            else:
                step = lo / 2 if kind == "short" else 2 * hi if kind == "long" else \
                    (min(max(kind, lo), hi) if delta is None else delta)
                t = cur = cur + step
            out.append({**tk, "state": {**tk["state"], TIME: t}})
        yield out


def _edges(run: list[dict], kinds: list, T) -> list[dict]:
    """The run on the solver's own intervals, each the float nearest to it that the runtime
    accepts as in dt (the solver's exact times sit on the jitter's edges, which a float sum
    can miss by an ulp), from the run's first time."""
    import math
    out, cur = [], None
    for tk, kind in zip(run, kinds):
        t = tk["state"].get(TIME)
        if kind is None:
            t = None
        elif kind == "first":
            cur = t
        elif kind == "same":
            t = cur
        elif kind in ("short", "long"):
            t = cur = cur + ((T.lo / 2) if kind == "short" else 2 * T.hi)
        else:
            t = cur + min(max(kind, T.lo), T.hi)
            while t - cur > T.hi:
                t = math.nextafter(t, -math.inf)
            while t - cur < T.lo:
                t = math.nextafter(t, math.inf)
            cur = t
        out.append({**tk, "state": {**tk["state"], TIME: t}})
    return out


def obligation_parts(env):
    """(id, kind, claim text, claim_of, monitor claim) for the temporal obligations."""
    model = model_of(env)
    spec = model.spec
    out = [(TERMINAL, "builtin", f"{spec.terminal} is permitted at every tick of every run",
            terminal_claim(spec),
            conj([model.tick.constraints[c].holds for c in spec.behaviours[spec.terminal].requires]))]
    for p in spec.properties:
        claim = next(q.claim for q in model.tick.properties if q.id == p.id)
        out.append((p.id, "property", p.text, property_claim(p), claim))
    return model, out


def comment(spec, oid: str, claim: str, k: int) -> str:
    return (f"{spec.id}: {oid}: {claim}\nk-induction over the controller's memory, k = {k}, "
            f"tick intervals in [{spec.dt[0]:g}, {spec.dt[1]:g}] s\n"
            "sat = a run from the initial memory where the claim fails within k ticks, or k+1 "
            "ticks from any memory where it holds k times, then fails")


def obligations(env, depths: dict) -> list:
    """The obligations of an envelope with time: the terminal behaviour and every property
    over runs (at their recorded k, default 1), the chains and assumptions as before."""
    from ..verify.prove import CHAINS, Obligation, _chains_script, _script
    model, parts = obligation_parts(env)
    spec = model.spec
    out = []
    for oid, kind, text, claim_of, claim in parts:
        k = int(depths.get(oid) or 1)
        out.append(Obligation(oid, kind, text, script(env, model, claim_of, k, comment(spec, oid, text, k)),
                              depth=k, temporal=Temporal(model, claim_of, claim, k, env)))
        if oid == TERMINAL:
            out.append(Obligation(CHAINS, "builtin", f"every fallback chain ends at {spec.terminal}",
                                  _chains_script(spec)))
            for a in spec.assumptions:
                sc, low = _script(env.spec, f"{spec.id}: assumption {a.id}: {a.text}")
                sc.add(low.lower(neg_bool(low.condition(a.holds))))
                out.append(Obligation(f"assumption.{a.id}", "assumption", a.text, sc.text()))
    return out + tick_robust_obligations(env)


def tick_envelope(env):
    """The tick spec as an ordinary envelope (memory, t and ~okt its exact variables; the
    properties that read no time): what a tick over boxes is judged by (temporal/boxes.py)."""
    tick = getattr(env, "_tick_envelope", None)
    if tick is None:
        from dataclasses import replace
        from ..envelope import Envelope
        model = model_of(env)
        timeless = {p.id for p in model.spec.properties if not uses_time(p.claim)}
        tick = Envelope(replace(model.tick, properties=[q for q in model.tick.properties
                                                        if q.id in timeless]))
        env._tick_envelope = tick
    return tick


def tick_robust_obligations(env) -> list:
    """For a spec that declares an uncertainty, at one tick from any memory (the memory, t
    and ~okt free): `builtin.robust-never-earlier` (the robust decision over the readings'
    box is never earlier in the chain than the exact decision at any point of it, with the
    same memory), and `robust.<property>` for each property that reads no time (the claim
    read at every point of the box, of the robust decision). A property over time is proved
    over runs for exact readings (docs/uncertainty.md)."""
    from ..verify.prove import Obligation
    from ..verify.robust_prove import NEVER_EARLIER, PREFIX, obligations as robust
    if not any(v.uncertainty > 0 for v in model_of(env).spec.variables.values()):
        return []
    out = []
    for ob in robust(tick_envelope(env), Obligation):
        if ob.id == NEVER_EARLIER:
            ob.claim = ("at every tick, whatever the controller's memory: the robust decision is "
                        "never earlier in the candidate's chain than the exact decision at any "
                        "point of the box")
        elif ob.id.startswith(PREFIX):
            ob.claim += ", at every tick, whatever the controller's memory"
        out.append(ob)
    return out


def per_tick(outcome, over_runs: dict | None = None):
    """A robust property at one tick from any memory that is not proved is `unknown`, not
    refuted: the memory a counterexample needs may be one no run reaches. The note says
    what the proof over runs (for exact readings) found: `over_runs` maps a property's id
    to the status of its obligation over runs."""
    from ..verify.prove import PROVED, UNKNOWN
    from ..verify.robust_prove import PREFIX
    ob = outcome.obligation
    if ob.kind == "robust" and ob.id.startswith(PREFIX) and outcome.status != PROVED:
        sat = any(r.result == "sat" for r in outcome.results.values())
        why = "its counterexample may need a memory no run reaches" if sat else \
            "a solver gave no answer in time"
        outcome.status, outcome.counterexample, outcome.confirmed = UNKNOWN, None, None
        outcome.note = (f"not proved at one tick from any memory ({why}); "
                        + over_runs_words((over_runs or {}).get(ob.id[len(PREFIX):])))
    return outcome


def over_runs_words(status: str | None) -> str:
    """What the proof over runs (exact readings) says of a property, in words."""
    from ..verify.prove import PROVED, REFUTED
    if status == PROVED:
        return "over runs the property is proved for exact readings"
    if status == REFUTED:
        return "over runs the property is refuted, even for exact readings"
    if status is None:
        return "the property is not proved over runs"
    return f"over runs the property is {status} for exact readings"


def search(env, ob, timeout_ms: int):
    """k-induction for one obligation: k = 1.. K_MAX, z3 on the base and step cases apart,
    then both solvers on the certificate script of the k that proves it.

    Each case is asked in exact reals first, which is fast where the float model is not (a
    rate is a division: nonlinear, and rounded). A run found there is a refutation once the
    runtime replays it (the run is the evidence, whatever found it); a step case satisfiable
    there moves on to the next k. Only the float model proves: a k is proved when its base
    and step cases are unsat in it, and the certificate is that script."""
    from ..verify.prove import PROVED, REFUTED, UNKNOWN, Obligation, Outcome, combine
    from ..verify.solvers import run as run_solvers
    tm = ob.temporal
    model, spec = tm.model, tm.model.spec
    last = None
    for k in range(1, K_MAX + 1):
        note = comment(spec, ob.id, ob.claim, k)
        text = script(env, model, tm.claim_of, k, note)
        ob_k = Obligation(ob.id, ob.kind, ob.claim, text, depth=k,
                          temporal=Temporal(model, tm.claim_of, tm.claim, k, env))
        fast = run_solvers(("z3",), script(env, model, tm.claim_of, k, note, ("base",), mode="exact"),
                           timeout_ms)["z3"]
        ce = ob_k.temporal.confirm(fast.model or {}) if fast.result == "sat" else None
        if ce is None and fast.result == "sat":       # a run away from rounding's edges
            fast = run_solvers(("z3",), script(env, model, tm.claim_of, k, note, ("base",),
                                               mode="exact", nice=True), timeout_ms)["z3"]
            ce = ob_k.temporal.confirm(fast.model or {}) if fast.result == "sat" else None
        if ce is not None:
            return Outcome(ob_k, REFUTED, {"z3": fast}, ce, True, note="a run found in exact "
                           "arithmetic, replayed by the runtime to the same verdict")
        base = script(env, model, tm.claim_of, k, note, ("base",))
        rb = run_solvers(("z3",), base, timeout_ms)["z3"]
        if rb.result == "sat":
            ce = ob_k.temporal.confirm(rb.model or {})
            results = {"z3": rb}                      # the run the runtime replays is the evidence
            if ce is None:                            # a run away from rounding's edges
                nice = run_solvers(("z3",), script(env, model, tm.claim_of, k, comment(
                    spec, ob.id, ob.claim, k), ("base",), nice=True), timeout_ms)["z3"]
                if nice.result == "sat":
                    ce = ob_k.temporal.confirm(nice.model or {})
                    if ce is not None:
                        results = {"z3": nice}
            if ce is not None:
                return Outcome(ob_k, REFUTED, results, ce, True)
            return Outcome(ob_k, UNKNOWN, results, note="the solver finds a run from the initial "
                           "memory that breaks the claim, but the runtime does not confirm it "
                           "(float rounding); nothing is claimed")
        if rb.result != "sat" and rb.result != "unsat":
            return Outcome(ob_k, UNKNOWN, {"z3": rb})
        if k < K_MAX:
            exact = script(env, model, tm.claim_of, k, note, ("step",), mode="exact")
            if run_solvers(("z3",), exact, timeout_ms)["z3"].result == "sat":
                continue                    # not inductive at k even in exact reals: next k
        step = script(env, model, tm.claim_of, k, note, ("step",))
        rs = run_solvers(("z3",), step, timeout_ms)["z3"]
        last = (ob_k, rs)
        if rs.result == "unsat":
            out = combine(env, ob_k, run_solvers(("z3", "cvc5"), text, timeout_ms), timeout_ms)
            if out.status == PROVED:
                out.note = f"proved by {k}-induction over the controller's memory"
            return out
        if rs.result != "sat":
            return Outcome(ob_k, UNKNOWN, {"z3": rs})
    ob_k, rs = last
    return Outcome(ob_k, UNKNOWN, {"z3": rs}, note=f"not {K_MAX}-inductive: no run from the "
                   f"initial memory breaks it within {K_MAX} ticks, but the induction does not "
                   "close (a stronger claim, e.g. an invariant of the memory, may prove it)")


def recheck(env, ob, recorded, timeout_ms: int = 10000):
    """Verification of a recorded refutation (`prove --verify`). Its evidence is its
    counterexample run: the runtime replays it from the initial memory to the decisions it
    records and to the claim broken at its last tick. The base case at the recorded k is
    given to both solvers again: neither may say that no such run exists. (The certificate's
    script asserts the base or the step case, and a model of the step case starts from an
    arbitrary memory: it is no run, so re-solving that script proves nothing either way.)"""
    from ..verify.prove import REFUTED, UNKNOWN, Outcome
    from ..verify.solvers import run as run_solvers
    tm = ob.temporal
    problem = replay_problem(env, tm, recorded)
    if problem:
        return Outcome(ob, UNKNOWN, {}, error=f"the recorded run does not replay: {problem}")
    spec = tm.model.spec
    base = script(env, tm.model, tm.claim_of, tm.depth, comment(spec, ob.id, ob.claim, tm.depth), ("base",))
    results = run_solvers(("z3", "cvc5"), base, timeout_ms)
    no = [k for k, r in results.items() if r.result == "unsat"]
    if no:
        return Outcome(ob, UNKNOWN, results, recorded, True,
                       f"{' and '.join(no)} find{'s' if len(no) == 1 else ''} no run of "
                       f"{tm.depth} ticks breaking the claim, but the runtime replays the recorded one")
    return Outcome(ob, REFUTED, results, recorded, True,
                   note="the recorded run replays to the same decisions and breaks the claim")


def replay_problem(env, tm: Temporal, recorded) -> str:
    """What is wrong with a recorded counterexample run ('' if the runtime replays it from
    the initial memory to its decisions, breaking the claim at its last tick)."""
    spec = tm.model.spec
    run = recorded.get("run") if isinstance(recorded, dict) else None
    if not isinstance(run, list) or not run or not all(isinstance(tk, dict) for tk in run):
        return "the certificate records no run of ticks"
    if len(run) > tm.depth:
        return f"it has {len(run)} ticks, more than the k = {tm.depth} it was found at"
    ticks = []
    for i, tk in enumerate(run):
        state, request = tk.get("state"), tk.get("request")
        if not isinstance(state, dict) or (request is not None and request not in spec.behaviours):
            return f"tick {i} has no state or names no behaviour as its request"
        state = _members_positional(spec, state)
        extra = [k for k in state if k not in spec.variables]
        if extra:
            return f"tick {i} reads {extra[0]!r}, which is no variable of {spec.id}"
        ticks.append({"state": {**state, TIME: tk.get("t")}, "request": request})
    rep = Monitor(env, tm.model, [tm.claim]).replay(ticks)
    for i, (tk, r) in enumerate(zip(run, rep)):
        if r["behaviour"] != tk.get("decision"):
            return f"at tick {i} the controller decides {r['behaviour']}, not {tk.get('decision')}"
    if rep[-1]["verdicts"][0] is not False:
        return "the claim is not broken at its last tick"
    return ""


def prove(env, *, timeout_ms: int = 10000, progress=None):
    from ..verify.prove import ProveReport, discharge
    from ..verify.solvers import cvc5_version, z3_version
    obs = obligations(env, {})
    outs = []
    runs: dict = {}                        # property id -> its status over runs
    for i, ob in enumerate(obs):
        if progress is not None:
            progress(ob.id, i, len(obs))
        out = (search(env, ob, timeout_ms) if ob.temporal is not None else
               per_tick(discharge(tick_envelope(env), ob, timeout_ms), runs) if ob.kind == "robust"
               else discharge(env, ob, timeout_ms))
        if ob.temporal is not None:
            runs[ob.id] = out.status
        outs.append(out)
    return ProveReport(env.id, env.version, env.digest, outs,
                       {"z3": z3_version(), "cvc5": cvc5_version()})


__all__ = ["Tick", "script", "Monitor", "Temporal", "obligation_parts", "run_from_model", "K_MAX",
           "TERMINAL", "comment", "model_of", "recheck", "replay_problem"]
