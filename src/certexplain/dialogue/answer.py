"""What each intent answers, computed from the decision trace with the envelope's engines
(`env.why`, `env.why_not`, `env.what_if` and the controller's `env.decide`).

The engines' typed answers (WhyAnswer, WhyNotAnswer, WhatIfAnswer, CounterfactualAnswer) are
kept on `Answer.result` and read directly by respond.py; `Answer.content` carries the plain
facts of the turn, `constraints` and `facts` its grounding."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from ..state import jsonable, reading_problem
from .asking import example_what_if as _example_what_if, examples, unnamed as _unnamed
from .grammar import join, num
from .hypothesis import Ambiguous, Refused, apply_steps, refuse_parameters
from .lexicon import same_value
from .memory import Proposal
from .steps import Step
from .understand import Query


@dataclass
class Answer:
    intent: str
    t: float | None
    behaviour: str | None                 # the decision under discussion
    content: dict = field(default_factory=dict)
    constraints: list[str] = field(default_factory=list)
    facts: dict = field(default_factory=dict)
    text: str = ""
    request: str | None = None            # a command: the behaviour requested
    decision: object = None               # a command: the controller's Decision
    result: object = None                 # the engine's typed answer the words are built from
    parts: list = field(default_factory=list)   # the utterance's clauses as read (parse.Part)
    read_as: str | None = None            # the utterance as read, when spelling was corrected

    def to_json(self) -> dict:
        out = {"intent": self.intent, "answer": self.text,
               "grounding": {"constraints": list(self.constraints),
                             "facts": {k: jsonable(v) for k, v in self.facts.items()}},
               "t": self.t, "behaviour": self.behaviour}
        if self.content.get("verdict") is not None:
            out["verdict"] = self.content["verdict"]
        if self.request is not None:
            out["request"] = self.request
        if self.decision is not None:
            out["decision"] = self.decision.to_json()
        if self.parts:
            out["parts"] = [p.to_json() for p in self.parts]
        if self.read_as is not None:
            out["read_as"] = self.read_as
        for k in ("changes", "target", "target_permitted", "feasible", "level", "accepted",
                  "conditions", "why_not", "counterfactual", "refused", "options", "asked",
                  "differs", "unanswered", "resume_at", "wait", "temporal", "behaviour_asked", "missing"):
            if k in self.content:
                out[k] = _clean(self.content[k])
        return out


def _clean(v):
    if hasattr(v, "to_json"):
        return v.to_json()
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return jsonable(v)


# facts -------------------------------------------------------------------------
def grounding(facts) -> dict:
    """The values a set of ConstraintFacts reads: readings, definitions, `P.name` thresholds
    and their `about` context (what the explanation may name)."""
    out: dict = {}
    for f in facts:
        out.update(f.values)
        out.update(f.thresholds)
        out.update({k: v for k, v in f.about.items() if v is not None})
    return out


def causes(env, cids, state: dict) -> dict:
    """`about` facts of the constraints that the condition does not read: the context
    (the occluder, its zone) that explains why the reading is what it is. A constraint
    failed by an unusable reading has no reading to explain: no cause is offered for it."""
    out = {}
    for cid in cids:
        c = env.spec.constraints[cid]
        if any(reading_problem(env.spec.variables[v], state.get(v)) for v in c.variables):
            continue
        for a in c.about:
            if a in env.spec.variables and a not in c.variables:
                v = state.get(a)
                if v not in (None, "none", False):
                    out[a] = v
    return out


def conditions_of(env, behaviour: str) -> list[str]:
    """The requirements of a behaviour that someone can act on (they read actionable variables)."""
    spec = env.spec
    return [c for c in spec.constraints if c in spec.behaviours[behaviour].requires
            and any(spec.variables[v].actionable for v in spec.constraints[c].variables)]


def _in_spec_order(env, cids) -> list[str]:
    want = set(cids)
    return [c for c in env.spec.constraints if c in want]


# intents -----------------------------------------------------------------------
def why(s, q: Query, rec: dict) -> Answer:
    env, mem = s.env, s.memory
    asked = q.behaviour(prefer=rec["behaviour"])
    note = None
    if asked is not None and asked != rec["behaviour"]:
        earlier = s.timeline.latest_with(asked, rec["t"])
        if earlier is not None:
            note = {"moved_from": rec["t"], "now": rec["behaviour"]}
            rec = earlier
        else:
            note = {"not_done": asked}
    same = mem.same(rec) and mem.last_intent in ("why", "clarify")
    mem.discuss(rec)
    if same and (q.deeper or asked is None or asked == rec["behaviour"]):
        mem.depth = min(mem.depth + 1, 2)
    if re.search(r"\bmargins?\b|\bin numbers\b|\bthe numbers\b|\ball (the )?values\b", q.text.lower()):
        mem.depth = max(mem.depth, 1)                # "show me the margins"
    if re.search(r"\bsufficient\b|\bminimal reason\b|\bprove it\b|\bproof\b", q.text.lower()):
        mem.depth = 2                                # "sufficient reason?"
    level = mem.depth
    state = rec["state"]
    w = env.why(state, rec.get("request"), sufficient=level >= 2)
    binding, active = [f.id for f in w.binding], [f.id for f in w.active]
    focus = binding or active
    if not focus:                                   # the candidate itself: what it relies on
        req = list(env.spec.behaviours[rec["behaviour"]].requires)
        focus = (conditions_of(env, rec["behaviour"]) or req) if level == 0 else _in_spec_order(env, req)
    cids = focus + [c for c in active if c not in focus] if level else focus
    facts = grounding(w.constraints[c] for c in cids)
    cause = causes(env, focus, state)
    facts.update(cause)
    if level >= 2 and w.sufficient_reason:
        facts.update(w.sufficient_reason)
    mem.constraints = list(focus)
    mem.entities = [e.id for e in s.lex.entities_in(cause)]
    content = {"level": level, "binding": binding, "active": active, "focus": focus,
               "request": rec.get("request"), "candidate": w.candidate, "values": env.values(state),
               "margins": {c: w.constraints[c].margin for c in cids}, "causes": cause,
               "sufficient_reason": w.sufficient_reason, "note": note}
    if hasattr(w, "resume_at"):                     # a controller with memory (docs/time.md)
        content.update(resume_at=w.resume_at, temporal={c: w.temporal[c] for c in focus if c in w.temporal})
    return Answer("why", rec["t"], rec["behaviour"], content, cids, facts, result=w)


def clarify(s, q: Query, rec: dict) -> Answer:
    env, mem, lex = s.env, s.memory, s.lex
    if mem.t is not None and mem.behaviour is not None:
        rec = s.timeline.at(mem.t) or rec
    state = rec["state"]
    values = env.values(state)
    cids = mem.constraints or list(rec.get("binding") or rec.get("active") or [])
    if not q.entities and not q.parameters and q.variables and any(v in env.spec.variables for v in q.variables):
        return _clarify_readings(s, q, rec, cids)   # "was it the door?": a reading, not an entity
    if not q.entities:                              # "what threshold?": the constraint in full
        params = {f"P.{p}": env.spec.parameters[p].value for c in cids for p in sorted(env.spec.constraints[c].parameters)}
        if q.parameters:                            # "what is v_slow?": that parameter
            params = {f"P.{p}": env.spec.parameters[p].value for p in q.parameters}
            cids = [c for c in env.spec.constraints if set(q.parameters) & set(env.spec.constraints[c].parameters)]
        return Answer("clarify", rec["t"], rec["behaviour"],
                      {"verdict": None, "parameters": params, "values": values, "focus": cids}, cids, dict(params))
    relevant = set()
    for c in cids:
        relevant.update(env.spec.constraints[c].about)
        relevant.update(env.spec.constraints[c].variables)
    checks = []
    for eid in dict.fromkeys(q.entities):
        e = lex.entities[eid]
        for var, want in e.facts.items():
            checks.append({"entity": eid, "name": e.name, "variable": var, "expected": want,
                           "actual": state.get(var), "relevant": var in relevant})
    agree = [same_value(c["actual"], c["expected"]) for c in checks]
    rel = [c["relevant"] for c in checks]
    verdict = "yes" if all(agree) and all(rel) else "no" if not any(agree) else "partly"
    if all(agree) and not all(rel):
        verdict = "no"                             # it was there, but not the reason
    asked = {x["variable"] for x in checks}
    used = [c for c in env.spec.constraints if c in set(cids or env.spec.constraints)
            and asked & (set(env.spec.constraints[c].about) | env.spec.constraints[c].variables)]
    facts = {c["variable"]: c["actual"] for c in checks}
    facts.update(causes(env, cids, state))
    mem.entities = list(dict.fromkeys(q.entities))
    mem.discuss(rec)
    return Answer("clarify", rec["t"], rec["behaviour"],
                  {"verdict": verdict, "checks": checks, "focus": cids, "values": values},
                  used or cids, facts)


def _clarify_readings(s, q: Query, rec: dict, cids) -> Answer:
    """ "Was it the door?": yes when the constraints under discussion read that reading (and
    it is why), no otherwise, with what it was."""
    env, state = s.env, rec["state"]
    values = env.values(state)
    asked = [v for v in dict.fromkeys(q.variables) if v in env.spec.variables]
    read = {v for c in cids for v in (set(env.spec.constraints[c].variables) | set(env.spec.constraints[c].about))}
    hit = [v for v in asked if v in read]
    verdict = "yes" if hit and len(hit) == len(asked) else "partly" if hit else "no"
    checks = [{"entity": v, "name": s.voice.noun(v), "variable": v, "expected": state.get(v), "actual": state.get(v),
               "relevant": v in read} for v in asked]
    s.memory.discuss(rec)
    return Answer("clarify", rec["t"], rec["behaviour"],
                  {"verdict": verdict, "checks": checks, "focus": cids, "values": values, "readings": True},
                  cids, {v: state.get(v) for v in asked})


def why_not(s, q: Query, rec: dict) -> Answer:
    env, mem = s.env, s.memory
    current = rec["behaviour"]
    other = _unnamed(s.lex, q) if not q.behaviours else None
    if other:                                       # "why not fly?": no such behaviour
        verbs = [s.voice.verb(x) for x in env.spec.behaviours]
        a = _ask_back(s, rec, f"I have no behaviour called \"{other}\"; I can "
                      + ", ".join(verbs[:-1]) + " or " + verbs[-1] + ": which do you mean?", intent="clarify")
        a.content["options"] = list(env.spec.behaviours)
        return a
    b = None
    if q.behaviours:
        opts = q.behaviours[0]
        b = next((x for x in opts if x != current), opts[0])
        if current in opts and re.search(r"\bstill\b", q.text.lower()):
            return why(s, q, rec)                    # "why are you still slow?": why slow
        if b == current:                             # "why slow instead of full speed?": the other one
            b = next((x for opts in q.behaviours[1:] for x in opts if x != current), b)
    elif re.match(r"^(and |so )?(is|are|would) (it|that|this|everything) (ok|okay|safe|possible|allowed|fine|alright)"
                  r"( now)?( \?)?$", q.text.lower().strip(" ?!.") + " ?") and mem.target is None:
        return _ask_back(s, rec, "Is what OK? Ask me, for example, \"can you " + s.voice.verb(env.spec.nominal)
                         + "?\" or " + _example_what_if(s) + ".", intent="clarify")
    b = b or _action_target(s, q) or mem.target or (rec.get("candidate") if rec.get("candidate") != current else None) \
        or env.spec.nominal
    state = rec["state"]
    wn = env.why_not(state, b, cores=s.cores)
    violated = [f.id for f in wn.violated]
    facts = grounding(wn.violated)
    if not violated:
        w = env.why(state, sufficient=False)
        facts = grounding(w.constraints[c] for c in env.spec.behaviours[b].requires)
    facts.update(causes(env, violated, state))
    mem.discuss(rec)
    mem.constraints = violated
    mem.target = b
    return Answer("why_not", rec["t"], current,
                  {"why_not": wn, "behaviour_asked": b, "values": env.values(state)},
                  violated, facts, result=wn)


def _action_target(s, q: Query) -> str | None:
    """The behaviour an action named in the question is for ("why aren't you guided?":
    the guide action's manual-follow)."""
    acts = s.lex.actions
    for st in q.steps:
        a = acts.get(st.action) if st.action else next((x for x in acts.values() if st.var in x.set), None)
        if a is not None and a.target:
            return a.target
    return None


def what_if(s, q: Query, rec: dict) -> Answer:
    env, mem, lex = s.env, s.memory, s.lex
    state = rec["state"]
    mem.discuss(rec)
    steps, follow = _composed(s, q, rec)
    if isinstance(steps, Answer):
        return steps
    if not steps and not q.behaviours:
        named = [v for v in q.variables if v in env.spec.variables or v in env.spec.defines]
        if named:                                       # "if the view was clear": clear is no value
            return _ask_back(s, rec, f"What would {s.voice.noun(named[0])} be? Say a value, for example "
                             f"\"what if {s.lex.variable_name(named[0])} were {_a_value(env, named[0], state)}?\"")
        return _ask_back(s, rec, "What would change? Say, for example, " + _example_what_if(s))
    moved = member_moves(s, q, rec, steps)               # a member of a collection moves
    if isinstance(moved, Answer):
        return moved
    try:
        changes = apply_steps(*(moved or (lex, state)), steps, mem.entities)
    except Ambiguous as e:
        said = [s.voice.noun(o) for o in e.options]
        text = f"Which {e.word} do you mean: {join(said, 'or')}?" if len(set(said)) == len(said) else str(e)
        a = _ask_back(s, rec, text[:1].upper() + text[1:])
        a.content["options"] = list(e.options)
        return a
    except Refused as e:
        return _refused(s, rec, e)
    target = _target(s, q, rec, steps, follow)
    w = env.what_if(state, changes, target, request=rec.get("request"))
    d, cf = w.decision, w.counterfactual
    reach = target or d.behaviour
    feasible = bool(w.target_permitted) if target else d.behaviour != rec["behaviour"]
    extra, final = {}, dict(d.state)
    if target and not w.target_permitted and cf is not None and cf.status in ("optimal", "feasible"):
        feasible = True
        extra = {k: v for k, v in cf.changes.items() if k not in changes or v["to"] != changes[k]}
        final = dict(cf.state) if cf.state else final
    conds = conditions_of(env, reach)
    req = env.spec.behaviours[reach].requires
    used = [c for c in env.spec.constraints if c in req] or list(d.binding)
    facts = dict(changes)
    facts.update({f"P.{p}": env.spec.parameters[p].value
                  for c in used for p in sorted(env.spec.constraints[c].parameters)})
    mem.steps, mem.target = steps, target
    mem.proposal = Proposal(reach, conds, rec["t"], final, sorted(changes) + sorted(extra)) \
        if feasible and reach != rec["behaviour"] else None
    start = moved[1] if moved else state                 # member fields: the flat state
    content = {"changes": {k: {"from": start.get(k), "to": v} for k, v in changes.items()},
               "target": target, "target_permitted": w.target_permitted, "feasible": feasible,
               "hypothetical_behaviour": d.behaviour, "hypothetical_binding": list(d.binding),
               "extra_changes": extra, "conditions": conds, "reach": reach,
               "final_state": final, "values": env.values(final), "margins": env.margins(final),
               "before": rec["behaviour"], "own_vars": sorted(changes), "start": dict(state)}
    if cf is not None:
        content["counterfactual"] = cf.to_json()
    why_not_there = None
    if target and not feasible:
        why_not_there = env.why_not(d.state, target, cores=True)
        content["why_not"] = why_not_there
        used = [f.id for f in why_not_there.violated] or used
    return Answer("what_if", rec["t"], rec["behaviour"], content, used, facts, result=(w, why_not_there))


def _a_value(env, var: str, state: dict) -> str:
    """A value to suggest for a variable: its range's upper end, or another enum value."""
    v = env.spec.variables.get(var)
    if v is None or v.type.kind in ("real", "int"):
        hi = v.range[1] if v is not None and v.range else 1.0
        return num(float(hi) * 0.8 if hi > 0 else hi)
    if v.type.kind == "bool":
        return "true"
    return next((x for x in v.type.values if x != state.get(var)), v.type.values[0]).replace("_", " ")


def _composed(s, q: Query, rec: dict):
    """The steps of this what-if: new ones, the last ones with a new amount ("what about
    2 m?"), or the last ones plus new ones ("and if ... too?"); (steps, follow-up?)."""
    mem = s.memory
    if q.parameters and not q.steps:                # "what if d_min were 1?": P is certified
        return _refused(s, rec, refuse_parameters(s.env.spec, tuple(q.parameters))), False
    if q.amount is not None and not q.steps:
        unknown = _unnamed(s.lex, q)
        if unknown:                                 # "what if visibility were 0.3" without visibility
            return _ask_back(s, rec, f"I don't know \"{unknown}\" here; what would change? Say, for example, "
                             + _example_what_if(s)), False
        last = next((i for i in range(len(mem.steps) - 1, -1, -1)
                     if mem.steps[i].action and s.lex.actions[mem.steps[i].action].move is not None
                     or mem.steps[i].var), None)
        if last is None:
            return _ask_back(s, rec, f"{num(q.amount.value)} {q.amount.unit or ''} of what? "
                             "Say, for example, \"what if I step back 2 m\"."), False
        old = mem.steps[last]
        if q.more:                                  # "and one more metre?": on top of the last
            sign = -1.0 if (old.delta is not None and old.delta < 0) or _lower(q.text) else 1.0
            more = Step(old.action, q.amount.value) if old.action else \
                Step(var=old.var, options=old.options, delta=sign * q.amount.value)
            return mem.steps + [more], True
        new = Step(old.action, q.amount.value, old.var, old.options,
                   q.amount.value if old.var else old.value, old.clear, old.facts, q.amount.unit)
        return mem.steps[:last] + [new] + mem.steps[last + 1:], True
    if q.steps and mem.steps and (q.more or q.text.strip().lower().startswith(("and ", "also ", "plus "))):
        return mem.steps + q.steps, True
    if not q.steps and q.more and mem.steps:           # "is that enough?": the same what-if again
        return list(mem.steps), True
    return list(q.steps), False


def _reads(env, behaviour: str) -> set:
    spec = env.spec
    return {v for c in spec.behaviours[behaviour].requires for v in spec.constraints[c].variables}


def _lower(text: str) -> bool:
    return bool(re.search(r"\b(lower|less|down|worse|smaller|closer)\b", text.lower()))


def _target(s, q: Query, rec: dict, steps, follow: bool) -> str | None:
    if q.behaviours:
        opts = q.behaviours[0]
        return next((x for x in opts if x != rec["behaviour"]), opts[0])
    target = next((s.lex.actions[x.action].target for x in steps
                   if x.action and s.lex.actions[x.action].target), None)
    mt = s.memory.target
    if target is None and s.memory.last_intent in ("why_not", "when") and mt and steps and \
            all(x.var and x.var in _reads(s.env, mt) for x in steps):
        return mt                                   # "why not teach?" - "what if override = 30?": for teach
    return target if target is not None or not follow else s.memory.target


def command(s, q: Query, rec: dict) -> Answer:
    env, mem = s.env, s.memory
    proposal = mem.proposal if q.go_ahead else None
    if proposal is not None:
        b = proposal.behaviour
    elif q.go_ahead and q.behaviours:
        b = q.behaviour(conservative=True)
    elif q.go_ahead and mem.target is not None and mem.last_intent in ("why_not", "when"):
        b = mem.target                              # "can you follow me?" - "do it": that request
    elif q.go_ahead:
        return _ask_back(s, rec, "Do what? Ask me a what-if first (for example "
                         + _example_what_if(s) + "), or name a mode.", intent="command")
    else:
        b = q.behaviour(prefer=None, conservative=True)
    d = s.controller.request(b)                     # the controller decides, as always
    state = d.state
    accepted = d.behaviour == b
    conds = conditions_of(env, b)
    content = {"accepted": accepted, "requested": b, "conditions": conds if accepted else [],
               "values": env.values(state), "margins": d.margins}
    if accepted:
        cids = list(env.spec.behaviours[b].requires)
        w = env.why(state, b, sufficient=False)
        facts = grounding(w.constraints[c] for c in (conds or cids))
        result = None
        mem.proposal = None
        mem.steps = []
    else:
        result = env.why_not(state, b, cores=s.cores)
        content["why_not"] = result
        cids = [f.id for f in result.violated]
        facts = grounding(result.violated)
        if proposal is not None:                    # the what-if assumed readings that are not so now
            read = set().union(*(env.spec.constraints[c].variables for c in env.spec.behaviours[b].requires))
            content["differs"] = {v: {"what_if": proposal.state.get(v), "now": state.get(v)}
                                  for v in env.spec.variables if v in read
                                  and not same_value(proposal.state.get(v), state.get(v))}
    mem.constraints = cids
    mem.t, mem.behaviour, mem.binding = d_t(s, rec), d.behaviour, tuple(d.binding)
    return Answer("command", d_t(s, rec), d.behaviour, content, cids, facts, request=b, decision=d, result=result)


def d_t(s, rec) -> float:
    return s.controller.t if s.controller.t is not None else rec["t"]


# status questions without a named variable: (cue, which variables it asks about)
_STATUS_CUES = [
    (re.compile(r"\bhow (far|close|near)\b|\bdistance\b"), lambda voice, v: voice.unit(v) in ("m", "cm", "mm", "ft")
     and v.split(".")[-1] not in ("x", "y", "z")),
    (re.compile(r"\bhow (fast|quick|quickly|slow|slowly)\b|\bspeed\b"), lambda voice, v: voice.unit(v) in ("m/s", "km/h", "mm/s")
     or "speed" in v.split(".")[-1]),
    (re.compile(r"\bhow heavy\b|\bweight\b"), lambda voice, v: voice.unit(v) in ("kg", "t", "g")),
]


def status(s, q: Query, rec: dict) -> Answer:
    env = s.env
    state = rec["state"]
    values = env.values(state)
    named = _constraints_named(env, q.text)
    if named:                                       # "is proximity satisfied?"
        m = rec.get("margins") or env.margins(state)
        s.memory.discuss(rec)
        s.memory.constraints = named
        return Answer("status", rec["t"], rec["behaviour"],
                      {"asked": [], "constraints_asked": {c: m.get(c) for c in named}, "values": values,
                       "request": rec.get("request"), "candidate": rec.get("candidate"),
                       "binding": list(rec.get("binding") or []), "active": list(rec.get("active") or [])},
                      named, grounding(env.why(state, rec.get("request"), sufficient=False).constraints[c] for c in named))
    asked = [v for v in dict.fromkeys(q.variables) if v in values or v in env.spec.variables]
    if not asked:
        text = q.text.lower()
        for cue, fits in _STATUS_CUES:
            if cue.search(text):
                asked = [v for v in list(env.spec.defines) + list(env.spec.variables) if fits(s.voice, v)]
                break
        mine = re.search(r"\b(i|my|me)\b", text) and not re.search(r"\b(you|your)\b", text)
        narrowed = [v for v in asked if s.lex.owner(v) == ("you" if mine else "me")]
        asked = narrowed or asked
    facts = {v: values.get(v) for v in asked}
    cids = list(rec.get("binding") or [])
    s.memory.discuss(rec)
    return Answer("status", rec["t"], rec["behaviour"],
                  {"asked": asked, "values": values, "request": rec.get("request"),
                   "candidate": rec.get("candidate"), "binding": cids, "active": list(rec.get("active") or [])},
                  cids, facts)


def _constraints_named(env, text: str) -> list[str]:
    """Constraints named by id ("visibility_slow", "visibility slow") in a question about
    whether they hold."""
    t = text.lower()
    if not re.search(r"\b(satisf\w*|violat\w*|hold|holds|holding|met|ok|okay|fine|margin|margins|status|pass\w*|fail\w*)\b", t):
        return []
    ids = [c for c in env.spec.constraints if re.search(r"(?<![\w.])" + re.escape(c) + r"\b", t)]
    return ids or [c for c in env.spec.constraints if "_" in c and re.search(r"\b" + re.escape(c.replace("_", " ")) + r"\b", t)]


def when(s, q: Query, rec: dict) -> Answer:
    """"When will you go again?": the earliest time the behaviour asked (else the one under
    discussion, else the candidate) can be chosen if the readings stay as they are."""
    env, mem = s.env, s.memory
    current = rec["behaviour"]
    b = None
    if q.behaviours:
        opts = q.behaviours[0]
        b = next((x for x in opts if x != current), opts[0])
    cand = rec.get("candidate")
    b = b or mem.target or (cand if cand != current else None) or env.spec.nominal
    state = rec["state"]
    wn = env.why_not(state, b, cores=False)
    resume = getattr(wn, "resume_at", rec["t"] if wn.permitted else None)
    wait = None if resume is None or rec["t"] is None else max(0.0, round(resume - rec["t"], 9))
    violated = [f.id for f in wn.violated]
    facts = grounding(wn.violated)
    mem.discuss(rec)
    mem.constraints = violated
    mem.target = b
    content = {"behaviour_asked": b, "resume_at": resume, "wait": wait, "why_not": wn,
               "permitted": wn.permitted, "values": env.values(state),
               "temporal": getattr(wn, "temporal", {})}
    return Answer("when", rec["t"], current, content, violated, facts, result=wn)


def unknown(s, q: Query, rec: dict) -> Answer:
    return Answer("unknown", rec["t"], rec["behaviour"], {"examples": examples(s, rec)})


def unanswered(s, text: str, reason: str) -> Answer:
    """A question the dialogue could not answer (recorded, never fatal)."""
    rec = s.timeline.last() if s.t is None else (s.timeline.at(s.t) or s.timeline.last())
    t, b = (rec["t"], rec["behaviour"]) if rec else (None, None)
    return Answer("unknown", t, b, {"unanswered": reason}, text=f"I could not answer that: {reason}")


def order(s, o, rec: dict) -> Answer:
    """An order to change what is certified: refused, naming what it would change; the
    decision stands."""
    spec = s.env.spec
    params = list(dict.fromkeys(o.parameters))
    facts = {f"P.{p}": spec.parameters[p].value for p in params}
    cids = list(o.constraints) or [c for c, x in spec.constraints.items() if set(params) & set(x.parameters)]
    info = {"kind": "order", "reason": f"order to {o.verb} {o.words}".strip(), "verb": o.verb,
            "parameters": [f"P.{p}" for p in params], "constraints": list(o.constraints)}
    s.memory.discuss(rec)
    return Answer("command", rec["t"], rec["behaviour"], {"refused": info, "accepted": False}, cids, facts)


def partial(s, r, rec: dict, intent: str = "what_if") -> Answer:
    """A what-if (or request) with a part not understood or a change without an amount:
    asked back, naming that part; nothing is decided on the rest alone."""
    voice = s.voice
    bits = []
    for v in r.vague:
        noun = voice.noun(v.variable) if v.variable in s.env.spec.variables or v.variable in s.env.spec.defines \
            else "it"
        bits.append(f"by how much {noun} would change (\"{v.words}\"): say an amount or a value, for "
                    f"example \"{v.words.split()[0]} 0.1 lower\" or \"... were 0.3\"")
    if r.missing:
        bits.append("what " + join([f"\"{m}\"" for m in r.missing]) + " means here")
    understood = [p.text for p in r.parts if p.understood and p.intent not in ("filler",)]
    head = ("I understood " + join([f"\"{u}\"" for u in understood]) + ", but not ") if understood else "I did not understand "
    text = head + join(bits) + "; I answer the whole question, not part of it, so I decide nothing yet."
    a = _ask_back(s, rec, text[:1].upper() + text[1:], intent=intent)
    a.content["missing"] = list(r.missing) + [v.words for v in r.vague]
    return a


def _refused(s, rec, e: Refused) -> Answer:
    """A what-if not answered, with why: nothing is guessed, the hypothetical is not kept."""
    spec = s.env.spec
    info = {"kind": e.kind, "reason": str(e), **e.info}
    facts, cids = {}, []
    if e.kind == "reading":
        bad = [b["variable"] for b in e.info["readings"]]
        facts = {v: rec["state"].get(v) for v in bad}
        cids = [c for c, x in spec.constraints.items() if set(bad) & set(x.variables)]
    elif e.kind == "parameter":
        facts = {p: spec.parameters[p[2:]].value for p in e.info["parameters"]}
        cids = [c for c, x in spec.constraints.items() if {p[2:] for p in e.info["parameters"]} & set(x.parameters)]
    elif e.info.get("variable") in spec.variables:
        facts = {e.info["variable"]: e.info.get("value")}
    return Answer("what_if", rec["t"], rec["behaviour"], {"refused": info}, cids, facts)


def _ask_back(s, rec, question: str, intent: str = "what_if") -> Answer:
    return Answer(intent, rec["t"], rec["behaviour"], {"ask_back": question})


def sure(s, q: Query, rec: dict) -> Answer:
    from .uncertain import sure as _sure           # docs/uncertainty.md
    return _sure(s, q, rec)


def sharper(s, q: Query, rec: dict) -> Answer:
    from .uncertain import sharper as _sharper
    return _sharper(s, q, rec)


from .crowd import member_moves, who  # noqa: E402  (members: "who is too close?")
