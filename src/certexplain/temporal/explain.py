"""Explanations over time: the single-state engines on the tick's instantiation, plus what
only time can say - how long a condition has held and how long it must, when it last held,
a rate and the samples it came from - and `resume_at`, the earliest time a behaviour can be
chosen if the readings stay as they are (None: waiting alone never gets there)."""
from __future__ import annotations

from dataclasses import dataclass, field, fields

from ..explain.answers import CounterfactualAnswer, WhatIfAnswer, WhyAnswer, WhyNotAnswer
from ..ir import show
from ..state import jsonable
from .resume import durations, resume_at, settled


def _num(v):
    return None if v is None else round(v, 9) if isinstance(v, float) else v


def temporal_facts(env, tick, cids=None) -> dict[str, list[dict]]:
    """constraint id -> one fact per temporal operator it reads, at this tick."""
    after = dict(zip(env._cell_names, tick.after))
    t = tick.time
    T = durations(env)
    margins = dict(zip(env.constraint_ids, tick.decision.values))
    out: dict[str, list[dict]] = {}
    for cid in (cids if cids is not None else env.constraint_ids):
        c = env.original.constraints[cid]
        items = []
        for op in env.temporal.lowering.operators_in(c.holds):
            cell = lambda f: after[op.cells[f].name]
            known = margins[cid] != float("-inf")
            if op.kind == "held_for":
                run = bool(cell("run"))
                held = (t - cell("start")) if run and t is not None else 0.0
                items.append({"operator": "held_for", "condition": show(op.arg), "holds_now": run,
                              "held": _num(held), "must": T[op.index],
                              "since": _num(cell("start")) if run else None,
                              "remaining": _num(max(0.0, T[op.index] - held)) if run else T[op.index],
                              "tainted": bool(cell("tainted")) if run else False, "known": known})
            elif op.kind in ("within", "earlier"):   # earlier: the memory before this tick
                mem = after if op.kind == "within" else dict(zip(env._cell_names, tick.memory))
                seen = bool(mem[op.cells["seen"].name])
                last = mem[op.cells["last"].name] if seen else None
                # a tick where it could not be told (a bad reading, or a box that straddles
                # the condition): the window waits on it as on a tick where it held
                unsure = mem[op.cells["last_unknown"].name] if mem[op.cells["unknown"].name] else None
                if unsure is not None and ((last is not None and unsure <= last) or
                                           t is None or t - unsure > T[op.index]):
                    unsure = None                      # older than the last sure one, or
                                                       # outside the window: it no longer counts
                latest = unsure if unsure is not None else last
                item = {"operator": op.kind, "condition": show(op.arg), "last_held": _num(last),
                        "last_unsure": _num(unsure),
                        "ago": _num(t - latest) if latest is not None and t is not None else None,
                        "window": T[op.index], "known": known}
                if op.kind == "within":
                    item["holds_now"] = seen and t is not None and last == t
                items.append(item)
            else:
                before = dict(zip(env._cell_names, tick.memory))
                b = lambda f: before[op.cells[f].name]
                valid = bool(b("valid")) and bool(cell("valid")) and t is not None
                slope = (cell("value") - b("value")) / (t - b("time")) if valid and t != b("time") else None
                items.append({"operator": "rate", "of": show(op.arg), "value": _num(slope),
                              "previous": _num(b("value")) if b("valid") else None,
                              "previous_t": _num(b("time")) if b("valid") else None, "known": known})
        if items:
            out[cid] = items
    return out


def _sentence(cid: str, f: dict) -> str:
    if f["operator"] == "held_for":
        if not f["holds_now"]:
            return f"{cid}: {f['condition']} does not hold now, and must hold for {f['must']:g} s"
        if not f["known"] and f["tainted"]:
            return (f"{cid}: {f['condition']} has held for {f['held']:g} s, but a reading just "
                    f"before could not be used, so it must hold {f['must']:g} s from {f['since']:g} s")
        return f"{cid}: {f['condition']} has held for {f['held']:g} s of the {f['must']:g} s it must"
    if f["operator"] in ("within", "earlier"):
        before = " before this tick" if f["operator"] == "earlier" else ""
        unsure = f.get("last_unsure")
        doubt = f"; at t = {unsure:g} s it could not be told ({f['ago']:g} s ago; the window is " \
            f"{f['window']:g} s)" if unsure is not None else ""
        if f["last_held"] is None:
            return f"{cid}: {f['condition']} has not held{before} in the last {f['window']:g} s" + doubt
        if doubt:
            return f"{cid}: {f['condition']} last held{before} at t = {f['last_held']:g} s" + doubt
        return (f"{cid}: {f['condition']} last held{before} at t = {f['last_held']:g} s "
                f"({f['ago']:g} s ago; the window is {f['window']:g} s)")
    if f["value"] is None:
        return f"{cid}: the rate of {f['of']} is not known yet (it needs two usable ticks)"
    return f"{cid}: {f['of']} changes at {f['value']:.4g} per s"


def _resume_text(env, behaviour: str, t, resume) -> str:
    if resume is None:
        return (f" Waiting alone will not bring back {behaviour}: with the readings as they "
                "are, it is never permitted.")
    if t is not None and resume == t:
        return ""
    wait = f" (in {resume - t:g} s)" if t is not None else ""
    return f" {behaviour} can resume at t = {resume:g} s{wait} if the readings stay as they are."


@dataclass
class TemporalWhyAnswer(WhyAnswer):
    """Why u_t at a tick of a run: the single-state answer, the temporal facts and resume_at."""
    t: float | None = None
    temporal: dict = field(default_factory=dict)
    resume_at: float | None = None
    memory: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        out = super().to_json()
        out.update({"t": self.t, "temporal": self.temporal, "resume_at": self.resume_at,
                    "memory": {k: jsonable(v) for k, v in self.memory.items()}})
        return out


@dataclass
class TemporalWhyNotAnswer(WhyNotAnswer):
    """Why not B at a tick; `resume_at` / `wait`: when B is permitted if the readings stay
    as they are, or - with `changes` - once they are changed so and then stay."""
    t: float | None = None
    temporal: dict = field(default_factory=dict)
    resume_at: float | None = None
    wait: float | None = None
    changes: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        out = super().to_json()
        out.update({"t": self.t, "temporal": self.temporal, "resume_at": self.resume_at,
                    "wait": self.wait, "changes": {k: {"from": jsonable(v["from"]), "to": jsonable(v["to"])}
                                                   for k, v in self.changes.items()}})
        return out


@dataclass
class TemporalCounterfactualAnswer(CounterfactualAnswer):
    t: float | None = None
    resume_at: float | None = None
    wait: float | None = None

    def to_json(self) -> dict:
        out = super().to_json()
        out.update({"t": self.t, "resume_at": self.resume_at, "wait": self.wait})
        return out


_MIXED: dict[tuple[type, type], type] = {}


def _lift(cls, base, **extra):
    """`base` (a single-state answer, possibly a robust one) with the temporal fields: an
    answer to a question about interval readings at a tick is both, and keeps both."""
    if type(base) is not cls.__mro__[1]:
        key = (cls, type(base))
        if key not in _MIXED:
            _MIXED[key] = dataclass(type(type(base).__name__.replace("Robust", "RobustTemporal"),
                                         (cls, type(base)), {}))
        cls = _MIXED[key]
    return cls(**{f.name: getattr(base, f.name) for f in fields(base)}, **extra)


def why(env, tick, **options) -> TemporalWhyAnswer:
    d = tick.decision
    w = env.at(tick).why(tick.readings, d.request, **options)
    w.input_errors = d.input_errors
    facts = temporal_facts(env, tick)
    resume = resume_at(env, tick, d.candidate)
    shown = [c for c in dict.fromkeys(list(d.binding) + list(d.active)) if c in facts]
    text = w.text
    if shown:
        text += " " + "; ".join(_sentence(c, f) for c in shown for f in facts[c]) + "."
    if d.behaviour != d.candidate:
        text += _resume_text(env, d.candidate, tick.time, resume)
    w.text = text
    return _lift(TemporalWhyAnswer, w, t=tick.time, temporal=facts, resume_at=resume,
                 memory=dict(zip(env._cell_names, tick.memory)))


def why_not(env, tick, behaviour: str, **options) -> TemporalWhyNotAnswer:
    env.check_behaviour(behaviour)
    wn = env.at(tick).why_not(tick.readings, behaviour, **options)
    wn.input_errors = tick.decision.input_errors
    req = env.spec.behaviours[behaviour].requires
    facts = temporal_facts(env, tick, [c for c in env.constraint_ids if c in req])
    resume = None if wn.permitted else resume_at(env, tick, behaviour)
    if wn.permitted:
        resume = tick.time
    shown = [f.id for f in wn.violated if f.id in facts]
    text = wn.text
    if shown:
        text += " " + "; ".join(_sentence(c, f) for c in shown for f in facts[c]) + "."
    if not wn.permitted:
        text += _resume_text(env, behaviour, tick.time, resume)
    changes = {}
    if not wn.permitted and resume is None and wn.fixable is False and _timed_core(env, wn.blocking_cores):
        found = change_and_wait(env, tick, behaviour, timeout=options.get("timeout", 5.0))
        if found is not None:                     # a change now, then a wait
            cf, resume = found
            changes = cf.changes
            text = text.replace("No change you can make fixes it: blocked by",
                                "No change fixes it at this tick: blocked by")
            text += " " + _change_wait_text(behaviour, cf, tick.time, resume)
            wn.counterfactual = {"target": behaviour,
                                 "command": f"certexplain counterfactual SPEC --state FILE --target {behaviour}",
                                 "python": f"env.counterfactual(state, {behaviour!r})"}
    wn.text = text
    wait = None if resume is None or tick.time is None else round(resume - tick.time, 9)
    return _lift(TemporalWhyNotAnswer, wn, t=tick.time, temporal=facts, resume_at=resume, wait=wait,
                 changes=changes)


def what_if(env, tick, changes, target: str | None = None, *, request: str | None = None,
            **options) -> WhatIfAnswer:
    """What-if at a tick: S' is formed on the tick's instantiation, then judged by the
    controller's own tick (the same memory and time) and, for a target it does not permit,
    answered by the counterfactual at that tick (with its wait)."""
    from ..explain.what_if import _text, judge
    if target is not None:
        env.check_behaviour(target, "target")
    base = env.at(tick).what_if(tick.readings, changes, target=None, request=request)
    run = {**base.decision.state, "t": tick.t}
    new = env.tick(run, tick.memory, request)
    d = new.decision
    permitted, cf = judge(env, d, target,
                          lambda: counterfactual(env, new, target, **options))
    text = _text(base.changes, tick.decision.behaviour, d, target, permitted, cf)
    return WhatIfAnswer(base.changes, tick.decision.behaviour, d, target, permitted, cf, text)


def _recheck(env, tick, cf, target: str) -> None:
    """Withdraw (in place) every state of `cf` that the controller's own tick - the same
    memory and time, over the boxes of the readings where it decides over boxes - does not
    let permit `target` (the instantiated envelope is the engines' model of that tick)."""
    from ..explain.counterfactual import recheck

    class _Tick:                               # env.decide of the tick, for recheck
        spec = env.spec

        @staticmethod
        def decide(state):
            return env.tick({**state, "t": tick.t}, tick.memory, tick.decision.request).decision

    recheck(_Tick, cf, target)


def counterfactual(env, tick, target: str, metric: str = "l1", **options) -> TemporalCounterfactualAnswer:
    cf = env.at(tick).counterfactual(tick.readings, target, metric=metric, **options)
    cf.input_errors = tick.decision.input_errors or cf.input_errors
    if not (options.get("exact") or options.get("robust") is False):   # point answers: re-checked at the centres
        _recheck(env, tick, cf, target)
    resume = resume_at(env, tick, target)
    if cf.status == "infeasible" and resume is None and _timed_core(env, cf.blocking_cores):
        found = change_and_wait(env, tick, target, metric, **options)
        if found is not None:                     # a change now, then a wait
            now, resume = found
            now.blocking_cores = cf.blocking_cores
            now.text = _change_wait_text(target, now, tick.time, resume, cost=True)
            now.reason = "; ".join(x for x in (now.reason, (
                "no change permits it at this tick (blocked by " + " and ".join(
                    "{" + ", ".join(c) + "}" for c in cf.blocking_cores) + "); the change is the "
                "cheapest after which, the readings then held still, waiting brings it: replayed "
                "on the controller")) if x)
            wait = round(resume - tick.time, 9)
            return _lift(TemporalCounterfactualAnswer, now, t=tick.time, resume_at=resume, wait=wait)
    wait = None if resume is None or tick.time is None else round(resume - tick.time, 9)
    if wait is not None and wait > 0:
        cf.text += f" Or wait {wait:g} s: {target} is permitted at t = {resume:g} s if the readings stay as they are."
    return _lift(TemporalCounterfactualAnswer, cf, t=tick.time, resume_at=resume, wait=wait)


def _timed_core(env, cores) -> bool:
    """Whether a blocking core names a constraint that reads the memory (a wait may free it)."""
    return bool(cores) and any(c in env._timed for core in cores for c in core)


def change_and_wait(env, tick, target: str, metric: str = "l1", **options):
    """(the cheapest change of the readings after which, the readings then held still,
    waiting brings `target` back, the time it is permitted) or None.

    The change is the counterfactual on the tick's instantiation at a settled memory
    (temporal/resume.py `settled`: every timer run out); the answer (and each alternative)
    then replaces this tick's readings and the controller runs on from this tick's memory
    (`resume_at`): only a change it replays to `target` is returned."""
    from ..envelope import Envelope
    if tick.time is None:
        return None
    mem, at = settled(env, tick, target)
    model = Envelope(env.temporal.instantiate(mem, at, True))
    cf = model.counterfactual(tick.readings, target, metric=metric, **options)
    request = tick.decision.request

    def replay(state):
        if state is None:
            return None
        return resume_at(env, env.tick({**state, "t": tick.t}, tick.memory, request), target)

    if cf.status not in ("optimal", "feasible"):
        return None
    resume = replay(cf.state)
    if resume is None:
        return None
    cf.alternatives = [a for a in cf.alternatives if replay(a.state) is not None]
    return cf, resume


def _change_wait_text(target: str, cf, t: float, resume: float, cost: bool = False) -> str:
    moves = ", ".join(f"{v} from {c['from']!r} to {c['to']!r}" if isinstance(c["to"], float)
                      else f"{v} from {c['from']} to {c['to']}" for v, c in cf.changes.items())
    wait = round(resume - t, 9)
    then = (f"then wait {wait:g} s: {target} is permitted at t = {resume:g} s"
            if wait > 0 else f"{target} is permitted at once")
    proof = (f" (cost {cf.cost:.6g}, {'proved optimal' if cf.status == 'optimal' else 'not proved optimal'})"
             if cost and cf.cost is not None else "")
    return (f"To allow {target}: change {moves}{proof}, keep the readings so, and {then}.")


__all__ = ["why", "why_not", "what_if", "counterfactual", "temporal_facts", "TemporalWhyAnswer",
           "TemporalWhyNotAnswer", "TemporalCounterfactualAnswer"]
