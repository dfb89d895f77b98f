"""What each intent answers, computed from the decision trace with the envelope's engines.

The result is structured (`Answer.content`); respond.py puts it into words for a role.
`grounding` names the constraints and the facts (variable/parameter values) used."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from ..state import jsonable
from . import grounding as engine
from .hypothesis import Ambiguous, Refused, apply_steps, refuse_parameters
from .memory import Proposal
from .understand import Query, Step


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
        for k in ("changes", "target", "target_permitted", "feasible", "level", "accepted",
                  "conditions", "why_not", "counterfactual", "refused", "options"):
            if k in self.content:
                out[k] = _clean(self.content[k])
        return out


def _clean(v):
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return jsonable(v)


# facts -------------------------------------------------------------------------
def constraint_facts(env, cids, state: dict, values: dict | None = None) -> dict:
    """The values a set of constraints reads: variables, definitions they mention, P entries,
    and their `about` context (what the explanation may name)."""
    values = env.values(state) if values is None else values
    out: dict = {}
    for cid in cids:
        c = env.spec.constraints[cid]
        for v in env.spec.variables:
            if v in c.variables and v in values:
                out[v] = values[v]
        for name in env.spec.defines:
            if name in c.about and name in values:
                out[name] = values[name]
        for p in sorted(c.parameters):
            out[f"P.{p}"] = values[f"P.{p}"]
        for a in c.about:
            if a in values:
                out[a] = values[a]
    return out


def causes(env, cids, state: dict) -> dict:
    """`about` facts of the constraints that the condition does not read: the context
    (the occluder, its zone) that explains why the reading is what it is. A constraint
    failed by an unusable reading has no reading to explain: no cause is offered for it."""
    from ..state import reading_problem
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
    same = (rec["t"], rec["behaviour"]) == (mem.t, mem.behaviour) and mem.last_intent in ("why", "clarify")
    mem.discuss(rec["t"], rec["behaviour"])
    if same and (q.deeper or asked is None or asked == rec["behaviour"]):
        mem.depth = min(mem.depth + 1, 2)
    level = mem.depth
    state = rec["state"]
    w = engine.why(env, state, rec.get("request"), sufficient=level >= 2)
    binding, active = w["binding"], w["active"]
    focus = binding or active
    if not focus:                                   # the candidate itself: what it relies on
        req = list(env.spec.behaviours[rec["behaviour"]].requires)
        focus = (conditions_of(env, rec["behaviour"]) or req) if level == 0 else req
    cids = focus + [c for c in active if c not in focus] if level else focus
    values = env.values(state)
    facts = constraint_facts(env, cids, state, values)
    cause = causes(env, focus, state)
    facts.update(cause)
    if level >= 2 and w.get("sufficient_reason"):
        facts.update(w["sufficient_reason"])
    mem.constraints = list(focus)
    mem.entities = [e.id for e in s.lex.entities_in(cause)]
    content = {"level": level, "binding": binding, "active": active, "focus": focus,
               "request": rec.get("request"),
               "candidate": w.get("candidate") or rec.get("candidate"), "values": values,
               "margins": {c: env.margins(state)[c] for c in cids}, "causes": cause,
               "sufficient_reason": w.get("sufficient_reason"), "note": note,
               "sufficient_minimal": w.get("sufficient_minimal")}
    return Answer("why", rec["t"], rec["behaviour"], content, cids, facts)


def clarify(s, q: Query, rec: dict) -> Answer:
    env, mem, lex = s.env, s.memory, s.lex
    if mem.t is not None and mem.behaviour is not None:
        rec = s.timeline.at(mem.t) or rec
    state = rec["state"]
    cids = mem.constraints or list(rec.get("binding") or rec.get("active") or [])
    if not q.entities:                              # "what threshold?": the constraint in full
        facts = constraint_facts(env, cids, state)
        return Answer("clarify", rec["t"], rec["behaviour"],
                      {"verdict": None, "parameters": {k: v for k, v in facts.items() if k.startswith("P.")},
                       "values": env.values(state), "focus": cids}, cids, facts)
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
    agree = [c["actual"] == c["expected"] for c in checks]
    rel = [c["relevant"] for c in checks]
    verdict = "yes" if all(agree) and all(rel) else "no" if not any(agree) else "partly"
    if all(agree) and not all(rel):
        verdict = "no"                             # it was there, but not the reason
    used = sorted({c for c in env.spec.constraints if any(x["variable"] in env.spec.constraints[c].about
                                                         or x["variable"] in env.spec.constraints[c].variables
                                                         for x in checks)}
                  & set(cids or env.spec.constraints), key=list(env.spec.constraints).index)
    facts = {c["variable"]: c["actual"] for c in checks}
    facts.update(causes(env, cids, state))
    mem.entities = list(dict.fromkeys(q.entities))
    mem.discuss(rec["t"], rec["behaviour"])
    return Answer("clarify", rec["t"], rec["behaviour"],
                  {"verdict": verdict, "checks": checks, "focus": cids, "values": env.values(state)},
                  used or cids, facts)


def why_not(s, q: Query, rec: dict) -> Answer:
    env, mem = s.env, s.memory
    current = rec["behaviour"]
    b = None
    other = _unnamed(s.lex, q) if not q.behaviours else None
    if other:                                       # "why not fly?": no such behaviour
        names = [s.lex.behaviour_name(x) for x in env.spec.behaviours]
        a = _ask_back(s, rec, f"I have no behaviour called \"{other}\". I can "
                      + ", ".join(names[:-1]) + " or " + names[-1] + ": which do you mean?", intent="clarify")
        a.content["options"] = list(env.spec.behaviours)
        return a
    if q.behaviours:
        opts = q.behaviours[0]
        b = next((x for x in opts if x != current), opts[0])
    b = b or mem.target or (rec.get("candidate") if rec.get("candidate") != current else None) \
        or env.spec.nominal
    state = rec["state"]
    wn = engine.why_not(env, state, b, cores=s.cores)
    violated = [v["constraint"] for v in wn["violated"]]
    facts = constraint_facts(env, violated or env.spec.behaviours[b].requires, state)
    facts.update(causes(env, violated, state))
    mem.discuss(rec["t"], current)
    mem.constraints = violated
    mem.target = b
    mem.last_intent = "why_not"
    return Answer("why_not", rec["t"], current,
                  {"why_not": wn, "behaviour_asked": b, "values": env.values(state),
                   "margins": env.margins(state)}, violated, facts)


_CUE_WORDS = set("""why not no do does did you i we it can could would will should may might must is are
was were be been being the a an to what how come still only instead now then so and but please just
ever yet mode anymore there that this me us my your let right take need needed get make able allowed
permitted possible ok okay safe from stop stopping stops prevent prevents preventing keep keeping
block blocking blocks hold holding holds ? ! . = either again also too already yourself""".split())


def _unnamed(lex, q: Query) -> str | None:
    """The words a why-not names that are no behaviour, entity, variable or action of the
    envelope ("fly" in "why not fly?"), or None when nothing is left over ("why not?")."""
    from .words import normalise, quantities, tokens
    from .understand import _AT, _match
    from .words import stem
    toks = tokens(_AT.sub(" ", normalise(q.text)))
    spans = [(m.start, m.end) for m in _match(lex, [stem(t) for t in toks])]
    spans += [(x.start, x.end) for x in quantities(toks)]
    left = [t for i, t in enumerate(toks) if t not in _CUE_WORDS and not any(a <= i < b for a, b in spans)]
    return " ".join(left) or None


def what_if(s, q: Query, rec: dict) -> Answer:
    env, mem, lex = s.env, s.memory, s.lex
    state = rec["state"]
    if (rec["t"], rec["behaviour"]) != (mem.t, mem.behaviour):
        mem.discuss(rec["t"], rec["behaviour"])
    steps = list(q.steps)
    follow = False
    if q.parameters and not steps:                  # "what if d_min were 1?": P is certified
        return _refused(s, rec, refuse_parameters(env.spec, tuple(q.parameters)))
    if q.amount is not None and not steps:
        last = next((i for i in range(len(mem.steps) - 1, -1, -1)
                     if mem.steps[i].action and lex.actions[mem.steps[i].action].move is not None
                     or mem.steps[i].var), None)
        if last is None:
            return _ask_back(s, rec, f"{_num(q.amount.value)} {q.amount.unit or ''} of what? "
                             "Say, for example, \"what if I step back 2 m\".")
        old = mem.steps[last]
        new = Step(old.action, q.amount.value, old.var, old.options,
                   q.amount.value if old.var else old.value, old.clear)
        steps = mem.steps[:last] + [new] + mem.steps[last + 1:]
        follow = True
    elif steps and (q.more or q.text.strip().lower().startswith(("and ", "also ", "plus "))) and mem.steps:
        steps = mem.steps + steps
        follow = True
    if not steps and not q.behaviours:
        return _ask_back(s, rec, "What would change? Say, for example, " + _example_what_if(lex))
    try:
        changes = apply_steps(lex, state, steps, mem.entities)
    except Ambiguous as e:
        a = _ask_back(s, rec, str(e))
        a.content["options"] = list(e.options)
        return a
    except Refused as e:
        return _refused(s, rec, e)
    target = None
    if q.behaviours:
        opts = q.behaviours[0]
        target = next((x for x in opts if x != rec["behaviour"]), opts[0])
    if target is None:
        target = next((lex.actions[x.action].target for x in steps
                       if x.action and lex.actions[x.action].target), None)
    if target is None and follow:
        target = mem.target
    w = engine.what_if(env, state, changes, target, request=rec.get("request"))
    d = w["decision"]
    reach = target or d.behaviour
    cf = w.get("counterfactual")
    feasible = bool(w["target_permitted"]) if target else d.behaviour != rec["behaviour"]
    extra = {}
    if target and not w["target_permitted"] and cf and cf.get("status") in ("optimal", "feasible"):
        feasible = True
        extra = {k: v for k, v in cf["changes"].items() if k not in changes or v["to"] != changes[k]}
    conds = conditions_of(env, reach) if reach else []
    final = dict(w["decision"].state)
    if extra and cf.get("state"):
        final = dict(cf["state"])
    req = env.spec.behaviours[reach].requires if reach else ()
    used = [c for c in env.spec.constraints if c in req] or list(d.binding)
    facts = {k: v for k, v in changes.items()}
    facts.update({f"P.{p}": env.spec.parameters[p].value
                  for c in used for p in sorted(env.spec.constraints[c].parameters)})
    mem.steps, mem.target = steps, target
    mem.proposal = Proposal(reach, conds, rec["t"]) if feasible and reach != rec["behaviour"] else None
    content = {"changes": {k: {"from": state.get(k), "to": v} for k, v in changes.items()},
               "target": target, "target_permitted": w["target_permitted"], "feasible": feasible,
               "hypothetical_behaviour": d.behaviour, "hypothetical_binding": list(d.binding),
               "extra_changes": extra, "conditions": conds, "reach": reach,
               "counterfactual": cf, "final_state": final, "values": env.values(final),
               "margins": env.margins(final), "before": rec["behaviour"], "own_vars": sorted(changes)}
    if target and not feasible:
        wn = engine.why_not(env, w["decision"].state, target, cores=True)
        content["why_not"] = wn
        used = [v["constraint"] for v in wn["violated"]] or used
    return Answer("what_if", rec["t"], rec["behaviour"], content, used, facts)


def command(s, q: Query, rec: dict) -> Answer:
    env, mem = s.env, s.memory
    if q.go_ahead and mem.proposal is not None:
        b = mem.proposal.behaviour
    elif q.go_ahead and q.behaviours:
        b = q.behaviour(conservative=True)
    elif q.go_ahead:
        return _ask_back(s, rec, "Do what? Ask me a what-if first (for example "
                         + _example_what_if(s.lex) + "), or name a mode.", intent="command")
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
        facts = constraint_facts(env, conds or cids, state)
        mem.proposal = None
        mem.steps = []
    else:
        wn = engine.why_not(env, state, b, cores=s.cores)
        content["why_not"] = wn
        cids = [v["constraint"] for v in wn["violated"]]
        facts = constraint_facts(env, cids, state)
    mem.constraints = cids
    mem.t, mem.behaviour = d_t(s, rec), d.behaviour
    a = Answer("command", d_t(s, rec), d.behaviour, content, cids, facts, request=b, decision=d)
    return a


def d_t(s, rec) -> float:
    return s.controller.t if s.controller.t is not None else rec["t"]


def status(s, q: Query, rec: dict) -> Answer:
    env = s.env
    state = rec["state"]
    values = env.values(state)
    asked = [v for v in q.variables if v in values]
    if not asked and re.search(r"\bhow (far|close|near)\b|\bdistance\b", q.text.lower()):
        asked = [v for v, words in s.lex.variable_words.items() if "distance" in words and v in values]
    facts = {v: values[v] for v in asked}
    cids = list(rec.get("binding") or [])
    s.memory.discuss(rec["t"], rec["behaviour"])
    return Answer("status", rec["t"], rec["behaviour"],
                  {"asked": asked, "values": values, "request": rec.get("request"),
                   "candidate": rec.get("candidate"), "binding": cids, "active": rec.get("active", [])},
                  cids, facts)


def unknown(s, q: Query, rec: dict) -> Answer:
    return Answer("unknown", rec["t"], rec["behaviour"], {"examples": examples(s.lex, rec)})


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


def _num(v: float) -> str:
    return f"{v:g}"


def _example_what_if(lex) -> str:
    a = next((a for a in lex.actions.values()), None)
    if a is not None:
        return f"\"what if I {a.words[0]}{' 1 m' if a.move else ''}?\""
    v = next((v for v, var in lex.env.spec.variables.items() if var.actionable and var.type.kind == "real"), None)
    return f"\"what if {v} = {lex.env.spec.variables[v].range[1]:g}?\"" if v else "\"what if ... = ...?\""


def examples(lex, rec: dict) -> list[str]:
    """What can be asked, in this envelope's own words."""
    b = rec["behaviour"]
    other = next((x for x in lex.env.spec.behaviours if x != b), b)
    ent = next((e for e in lex.entities.values() if e.words), next(iter(lex.entities.values()), None))
    out = [f"Why did you {lex.behaviour_name(b)}?", f"Why didn't you {lex.behaviour_name(other)}?",
           f"What if ... ? e.g. {_example_what_if(lex)}"]
    if ent is not None:
        out.append(f"Was it {ent.name}?")
    out += ["Do it. (after a what-if that works)", "What are you doing?"]
    return out
