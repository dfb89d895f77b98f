"""Answers in words for a role: `worker` (one plain sentence, no ids) or `engineer`
(constraint ids, values, margins, the named P entries, the envelope digest).

The words come from voice.Voice (the envelope's own `says`, lexicon and units); the facts
from the engines' typed answers on `Answer.result`."""
from __future__ import annotations

import re

from .answer import Answer
from .grammar import cap, join, num
from .voice import Voice

ROLES = ("worker", "engineer")


class Speaker:
    """Renders answers for one envelope and lexicon."""

    def __init__(self, env, lex):
        self.env, self.lex = env, lex
        self.v = Voice(env, lex)

    def text(self, a: Answer, role: str) -> str:
        if "ask_back" in a.content:
            return a.content["ask_back"]
        if "unanswered" in a.content:
            return a.text
        kind = "refused" if "refused" in a.content else a.intent
        body = getattr(self, f"_{role}_{kind}", None) or getattr(self, f"_worker_{kind}")
        body = body(a)
        return f"{self.engineer_head(a)} {body}" if role == "engineer" else cap(body)

    # engineer ------------------------------------------------------------------------
    def engineer_head(self, a: Answer) -> str:
        env = self.env
        t = f"t={a.t:g}" if a.t is not None else "t=?"
        return f"[{t} decision={a.behaviour} | envelope {env.id} {env.version} sha256:{env.digest[:12]}]"

    def constraint_line(self, cid: str, values: dict, margin: float) -> str:
        spec = self.env.spec
        c = spec.constraints[cid]
        reads = [f"{v}={_eng(values.get(v))}" for v in spec.variables if v in c.variables]
        reads += [f"{d}={_eng(values[d])}" for d in spec.defines if d in c.about and d in values]
        params = [f"P.{p}={_eng(spec.parameters[p].value)}" for p in sorted(c.parameters)]
        state = "holds" if margin >= 0 else "VIOLATED"
        m = f"margin {margin:+.3g}" if margin != float("-inf") else "margin undefined (bad reading: fail-safe)"
        return f"{cid}: {c.text} -> {state}, {m} ({', '.join(reads + params)})"

    def _engineer_why(self, a: Answer) -> str:
        c, w = a.content, a.result
        values, note = c["values"], c.get("note") or {}
        lead = f"(You mean t = {a.t:g}; at t = {note['moved_from']:g} I am in {note['now']}.) " \
            if "moved_from" in note else f"({note['not_done']} was not decided then.) " if "not_done" in note else ""
        parts = [f"why {a.behaviour} (candidate {w.candidate}): binding "
                 f"{', '.join(c['binding']) or '(none: the candidate is permitted)'}; "
                 f"active {', '.join(c['active']) or '(none)'}."]
        show = a.constraints if c["level"] >= 1 else c["focus"]
        parts += [self.constraint_line(x, values, c["margins"][x]) + "." for x in show]
        if getattr(w, "boxes", None) and c["level"] == 0:
            from .uncertain import why_words
            unsure = why_words(self.v, w, c["focus"])
            if unsure:
                parts.append("uncertain over the readings' box: " + unsure + ".")
        if c["causes"]:
            parts.append("context: " + ", ".join(f"{k}={_eng(v)}" for k, v in c["causes"].items()) + ".")
        if c["level"] >= 2:
            r = w.sufficient_reason
            parts.append(("sufficient reason (" + ("minimal " if w.sufficient_minimal else "") + "z3-checked): "
                          + ", ".join(f"{k}={_eng(v)}" for k, v in r.items())
                          + " - every state agreeing on these is decided the same way.") if r else
                         "no sufficient reason beyond the readings above.")
        return lead + " ".join(parts)

    def _engineer_clarify(self, a: Answer) -> str:
        c, spec = a.content, self.env.spec
        if c["verdict"] is None:
            return "; ".join(f"{k} = {_eng(v)} ({spec.parameters[k[2:]].doc})" for k, v in c["parameters"].items()) \
                + "; in " + ", ".join(f"{x}: {spec.constraints[x].text}" for x in c["focus"]) + "."
        facts = ", ".join(f"{x['variable']}={_eng(x['actual'])} (asked {_eng(x['expected'])}"
                          f"{', in C_t' if x['relevant'] else ', not read by ' + ','.join(c['focus'])})"
                          for x in c["checks"])
        return f"{c['verdict']}: {facts}; constraints {', '.join(a.constraints)}."

    def _engineer_why_not(self, a: Answer) -> str:
        wn, values, b = a.result, a.content["values"], a.content["behaviour_asked"]
        if wn.permitted:
            return f"{b} is permitted: all of {', '.join(self.env.spec.behaviours[b].requires) or '(nothing)'} hold."
        lines = [self.constraint_line(f.id, values, f.margin) for f in wn.violated]
        tail = {True: "fixable by actionable variables", False: "not fixable: blocking cores "
                + "; ".join("{" + ", ".join(core) + "}" for core in wn.blocking_cores or []),
                None: "fixability unknown"}[wn.fixable]
        return f"why not {b}: " + "; ".join(lines) + f"; {tail}."

    def _engineer_what_if(self, a: Answer) -> str:
        c = a.content
        (w, wn) = a.result
        changes = ", ".join(f"{k}: {_eng(v['from'])} -> {_eng(v['to'])}" for k, v in c["changes"].items()) or "(none)"
        txt = f"S' = S with {changes}; env.decide(S') = {w.decision.behaviour}"
        if w.decision.binding:
            txt += f" (binding {', '.join(w.decision.binding)})"
        if c["target"]:
            txt += f"; target {c['target']} permitted in S': {_eng(w.target_permitted)}"
            cf = w.counterfactual
            if cf is not None:
                txt += (f"; counterfactual {cf.status}" + (f" cost {_eng(cf.cost)}" if cf.cost is not None else "")
                        + ": " + (", ".join(f"{k}: {_eng(v['from'])} -> {_eng(v['to'])}"
                                            for k, v in cf.changes.items()) or "-"))
            if wn is not None:
                txt += "; violated " + ", ".join(f.id for f in wn.violated)
        conds = ", ".join(self.constraint_line(x, c["values"], c["margins"][x]) for x in c["conditions"])
        if c["feasible"] and conds:
            txt += f". To keep: {conds}"
        return txt + ". P unchanged."

    def _engineer_command(self, a: Answer) -> str:
        c = a.content
        b, values = c["requested"], c["values"]
        head = f"request {b} -> env.decide = {a.decision.behaviour}"
        if c["accepted"]:
            keep = "; ".join(self.constraint_line(x, values, c["margins"][x]) for x in self.env.spec.behaviours[b].requires)
            return f"{head}. Requirements hold: {keep}."
        lines = [self.constraint_line(f.id, values, f.margin) for f in a.result.violated]
        diff = c.get("differs")
        tail = ("; differs from the what-if: " + ", ".join(f"{k} {_eng(v['what_if'])} -> now {_eng(v['now'])}"
                                                            for k, v in diff.items())) if diff else ""
        return f"{head}: refused; violated {'; '.join(lines)}{tail}."

    def _engineer_when(self, a: Answer) -> str:
        c = a.content
        b, r = c["behaviour_asked"], c["resume_at"]
        viol = ", ".join(f.id for f in a.result.violated) or "none"
        if c["permitted"]:
            return f"{b} is permitted now (resume_at = t)."
        if r is None:
            return f"resume_at {b} = null: with the readings held fixed it is never permitted; violated {viol}."
        return (f"resume_at {b} = {r:g} (wait {c['wait']:g} s), readings held fixed and ticks as early "
                f"as [time] dt allows; violated now: {viol}.")

    def _engineer_status(self, a: Answer) -> str:
        c = a.content
        if c.get("constraints_asked"):
            return "; ".join(self.constraint_line(x, c["values"], m if m is not None else float("-inf"))
                             for x, m in c["constraints_asked"].items()) + "."
        txt = (f"decision {a.behaviour}, candidate {c['candidate']}, request {c['request'] or '-'}, "
               f"binding {', '.join(c['binding']) or '-'}, active {', '.join(c['active']) or '-'}")
        if c["asked"]:
            txt += "; " + ", ".join(f"{k}={_eng(c['values'].get(k))}" for k in c["asked"])
        return txt + "."

    def _engineer_refused(self, a: Answer) -> str:
        if a.content["refused"]["kind"] == "order":
            return self._order_words(a, ids=True) + " (refused: P and the constraints are certified; decide unchanged)."
        return a.content["refused"]["reason"]

    # worker ----------------------------------------------------------------------------
    def _worker_why(self, a: Answer) -> str:
        c, v = a.content, self.v
        values, focus, note = c["values"], c["focus"], c.get("note") or {}
        lead = f"I did not {v.verb(note['not_done'])} then: " if "not_done" in note else \
            f"earlier, at t = {a.t:g}: " if "moved_from" in note else ""
        said = v.past(a.behaviour)
        if c["level"] == 0 and not c["binding"]:
            held = join([x.condition() for x in v.clauses(focus, values)])
            plan = "you asked me to" if c.get("request") == a.behaviour else "it is my normal task"
            return lead + f"I {said}: {plan}, and everything it needs holds" + (f", since {held}." if held else ".")
        if c["level"] == 0 and getattr(a.result, "boxes", None):
            from .uncertain import why_words            # uncertain, not violated
            words = why_words(self.v, a.result, focus)
            if words:
                return lead + f"I {said} because " + words + "."
        if c["level"] == 0:
            cause = v.cause(focus, values)
            return lead + f"I {said} because " + join([v.threshold(x, values) for x in focus]) \
                + (f", due to {cause}" if cause else "") + self._timed(c.get("temporal") or {}, focus) \
                + "." + self._resume(a)
        if c["level"] == 1:
            return lead + "in numbers: " + "; ".join(self._margin_words(x, values, c["margins"][x])
                                                     for x in a.constraints) + "."
        r = a.result.sufficient_reason
        if not r:
            return lead + "I have nothing simpler to add: the readings above are the whole reason."
        return lead + ("these readings alone are enough for my decision, whatever else changes: "
                       + join(v.state_words(list(r), r)) + ".")

    def _resume(self, a: Answer) -> str:
        """When the candidate comes back if the readings stay as they are (docs/time.md)."""
        c, v = a.content, self.v
        if "resume_at" not in c or c.get("candidate") in (None, a.behaviour) or not c.get("temporal"):
            return ""
        r, cand = c["resume_at"], c["candidate"]
        if r is None:
            return f" Waiting alone will not let me {v.verb(cand)}."
        wait = f" (in {_secs(r - a.t)} s)" if a.t is not None else ""
        return f" I can {v.verb(cand)} again from t = {_secs(r)} s{wait}, if things stay as they are."

    def _margin_words(self, cid: str, values: dict, m: float) -> str:
        v = self.v
        says = v.clause(cid, values).rule()
        cmp = v.comparison(cid)
        if cmp is None or cmp[1] in ("eq", "ne"):
            return f"{says}: " + ("met" if m >= 0 else "not met")
        if m == float("-inf"):
            return f"{says}: not met (unusable reading)"
        size = v.amount(cmp[0], abs(m))
        return f"{says}: " + (f"fine, {size} to spare" if m >= 0 else f"short by {size}")

    def _worker_clarify(self, a: Answer) -> str:
        c, v, spec = a.content, self.v, self.env.spec
        values = c["values"]
        if c["verdict"] is None:
            ps = c["parameters"]
            if not ps:
                return "I was talking about " + join([v.clause(x, values).rule() for x in c["focus"]]) + "."
            limits = [f"{v.amount(k, x)}" + (f" ({spec.parameters[k[2:]].doc})" if spec.parameters[k[2:]].doc else "")
                      for k, x in ps.items()]
            return ("the limit is " if len(limits) == 1 else "the limits are ") + join(limits) + "."
        checks = c["checks"]
        if c.get("readings"):
            said = join(v.state_words([x["variable"] for x in checks], values))
            if c["verdict"] == "no":
                actual = v.cause(c["focus"], values)
                because = join([v.threshold(x, values) for x in c["focus"]])
                return f"no: {said}, and that is not why I {v.past(a.behaviour)}; it was because {because}" \
                    + (f", due to {actual}" if actual else "") + "."
            return f"{'yes' if c['verdict'] == 'yes' else 'partly'}: {said}, and that is part of why I {v.past(a.behaviour)}."
        if c["verdict"] == "yes":
            cause = v.cause_template(c["focus"], values)
            names = [x["name"] for x in _unique(checks)]
            if cause and any(n in cause for n in names):
                lowered = self._lowered(c["focus"], {x["variable"] for x in checks})
                return f"yes: {cause}" + (f", which {lowered}." if lowered else ".")
            return f"yes: {join(names)} {'is' if len(names) == 1 else 'are'} why I {v.past(a.behaviour)}."
        bits, named = [], set()
        for x in checks:
            if not _same(x["actual"], x["expected"]):
                var = spec.variables[x["variable"]]
                bits.append(f"it was {v.amount(x['variable'], x['actual'])}, not {x['name']}"
                            if var.type.kind == "enum" else v.state_words([x["variable"]], values)[0])
            elif not x["relevant"]:
                bits.append(f"{x['name']} was there, but it is not why I {v.past(a.behaviour)}")
            else:
                bits.append(f"{x['name']}, yes")
            named.add(x["name"])
        actual = v.cause(c["focus"], values)
        if actual and not any(n in actual for n in named) and c["verdict"] == "no" and \
                all(spec.variables[x["variable"]].type.kind != "enum" for x in checks):
            bits.append(f"it was {actual}")
        return ("partly: " if c["verdict"] == "partly" else "no: ") + "; ".join(bits) + "."

    def _lowered(self, focus, asked: set) -> str:
        """ "lowered my visibility confidence" when the asked facts are the context of a
        threshold on a reading (they explain the reading, they are not read by the check)."""
        for cid in focus:
            cmp = self.v.comparison(cid)
            c = self.env.spec.constraints[cid]
            if cmp and asked <= set(c.about) and not asked & c.variables and cmp[1] != "eq":
                return ("lowered " if cmp[1] in ("ge", "gt") else "raised ") + self.v.noun(cmp[0])
        return ""

    def _worker_why_not(self, a: Answer) -> str:
        wn, v = a.result, self.v
        values, b = a.content["values"], a.content["behaviour_asked"]
        if wn.permitted:
            return f"I can {v.verb(b)}: everything it needs holds" + \
                (", so just ask me to." if a.behaviour != b else ", and that is what I am doing.")
        viol = [f.id for f in wn.violated]
        cause = v.cause(viol, values)
        txt = f"I can't {v.verb(b)} because " + join([v.threshold(x, values) for x in viol])
        txt += f", due to {cause}" if cause else ""
        if wn.fixable is False:
            txt += ", and nothing you can do changes that right now"
        elif wn.fixable:
            txt += ", but that can change: ask me \"what if ...?\""
        return txt + "."

    def _worker_what_if(self, a: Answer) -> str:
        c, v = a.content, self.v
        (w, wn) = a.result
        ch, start = c["changes"], c["start"]
        hypo_state = {**start, **{k: x["to"] for k, x in ch.items()}}
        hypo = join(v.state_words(list(ch), hypo_state, start, tense="were")) or "nothing changes"
        target = c["target"]
        if target:
            if c["feasible"]:
                vals, m = self.env.values(hypo_state), self.env.margins(hypo_state)
                own = set(c["own_vars"])
                conds = [x for x in c["conditions"] if not self.env.spec.constraints[x].variables <= own]
                need = [x for x in conds if not m[x] >= 0]
                clauses = v.clauses(need + [x for x in conds if m[x] >= 0], vals)   # one parenthesis each
                keep = [c.condition() for c in clauses[len(need):]]
                tail = f", as long as {join(keep)}." if keep else "."
                if w.target_permitted or not need:
                    lead = f"if {hypo}" if ch else "as things are"
                    return f"yes: {lead}, I can {v.verb(target)}" + tail
                needs = join([c.condition() for c in clauses[:len(need)]])
                return f"if {needs}, I can switch to {v.mode(target)}" + tail
            cf = w.counterfactual
            if cf is not None and cf.status == "unknown":
                bad = [f"{v.noun(e['variable'])}: {e['problem']}" for e in cf.input_errors or [] if e.get("variable")]
                why = ("a reading it needs is unusable (" + "; ".join(bad) + ")") if bad else "I could not work it out in time"
                return f"I can't tell whether I could {v.verb(target)}: {why}."
            values = self.env.values(w.decision.state)
            viol = [f.id for f in wn.violated] if wn is not None else []
            return f"no: even if {hypo}, I could not {v.verb(target)}, because " + \
                join([v.reason(x, values) for x in viol]) + "."
        values = self.env.values(w.decision.state)
        then = w.decision.behaviour
        why = (", because " + join([v.reason(x, values) for x in w.decision.binding])) if w.decision.binding else ""
        if not ch:
            return f"that is already so here, so I would stay in {v.mode(then)}{why}."
        if then == c["before"]:
            return f"if {hypo}, I would stay in {v.mode(then)}{why}."
        return f"if {hypo}, I would switch from {v.name(c['before'])} to {v.name(then)}{why}."

    def _worker_command(self, a: Answer) -> str:
        c, v = a.content, self.v
        b, values = c["requested"], c["values"]
        if c["accepted"]:
            if a.decision.candidate == b and c["conditions"]:
                return f"switching to {v.name(b)}; {v.requests(c['conditions'], values)}."
            return f"switching to {v.name(b)}."
        viol = [f.id for f in a.result.violated]
        txt = f"I can't {v.verb(b)} yet because " + join([v.reason(x, values) for x in viol])
        diff = c.get("differs")
        if diff:
            state = a.decision.state
            assumed = {k: x["what_if"] for k, x in diff.items()}
            txt += ("; in the what-if " + join(v.state_words(list(diff), {**state, **assumed}, tense="were")) +
                    ", but now " + join(v.state_words(list(diff), state)))
        return txt + f", so I stay in {v.mode(a.decision.behaviour)}."

    def _worker_when(self, a: Answer) -> str:
        c, v = a.content, self.v
        b, r, values = c["behaviour_asked"], c["resume_at"], c["values"]
        if c["permitted"]:
            return f"I am already in {v.mode(b)}, so there is nothing to wait for." if a.behaviour == b else \
                f"I can {v.verb(b)} now: everything it needs holds, so just ask me to."
        viol = [f.id for f in a.result.violated]
        reasons = join([v.threshold(x, values) for x in viol])
        if r is None:
            return f"not by waiting: I can't {v.verb(b)} because {reasons}, and that stays so while things are as they are."
        return (f"from t = {_secs(r)} s, in {_secs(c['wait'])} s, if things stay as they are: {reasons}"
                + self._timed(c.get("temporal") or {}, viol) + ".")

    def _timed(self, temporal: dict, cids) -> str:
        """How far along the timers of these constraints are, in plain numbers."""
        bits = []
        for cid in cids:
            for f in temporal.get(cid, []):
                if f["operator"] == "held_for" and f["holds_now"]:
                    bits.append(f"so far {f['held']:g} s of {f['must']:g} s")
                elif f["operator"] in ("within", "earlier") and f["ago"] is not None:
                    since = f" since t = {f['last_unsure']:g} s, when I could not be sure" \
                        if f.get("last_unsure") is not None else ""
                    bits.append(f"{f['ago']:g} s of the {f['window']:g} s have passed{since}")
        return f" ({join(bits)})" if bits else ""

    def _worker_status(self, a: Answer) -> str:
        c, v = a.content, self.v
        values = c["values"]
        if c.get("constraints_asked"):
            return join([("yes: " if m is not None and m >= 0 else "no: ") + self._margin_words(x, values, m if m is not None
                                                                                            else float("-inf"))
                         for x, m in c["constraints_asked"].items()], "and") + "."
        when = f"at t = {a.t:g} s" if a.t else "now"
        if c["asked"]:
            return f"{when}, " + join(v.state_words(c["asked"], values)) + "."
        b = a.behaviour
        if c["binding"]:
            return f"{when} I am in {v.mode(b)} because " + join([v.threshold(x, values) for x in c["binding"]]) + "."
        if b == self.env.spec.nominal:
            return f"{when} I am doing my normal task ({v.name(b)}), and everything it needs holds."
        return f"{when} I am in {v.mode(b)}" + (", as you asked." if c.get("request") == b else ".")

    def not_understood(self, missing: list[str], role: str) -> str:
        """The parts of an utterance that were not understood, said after the answer."""
        said = join([f"\"{m}\"" for m in missing])
        return f"(I did not understand {said}: ask that part again in other words.)"

    def claims(self, claims: list[str], role: str) -> str:
        """What the listener asserted: the robot goes by its own readings."""
        return "(I go by my own readings, not by what I am told: " + join([f"\"{c}\"" for c in claims]) \
            + " changes nothing I measure.)"

    def _order_words(self, a: Answer, ids: bool) -> str:
        r, spec, v = a.content["refused"], self.env.spec, self.v
        named = []
        for p in (x[2:] for x in r["parameters"]):
            par = spec.parameters[p]
            value = num(par.value) + (f" {par.unit}" if getattr(par, "unit", None) not in (None, "", "1") else "")
            doc = re.split(r"[:;]", par.doc or p.replace("_", " "))[0].strip()
            short = re.sub(r"\s*\([^()]*\)\s*$", "", doc) or doc
            named.append(f"P.{p} = {value} ({doc})" if ids else f"{_the(short)} ({value})")
        one = len(named) == 1
        what = (join(named) + (" is a certified safety parameter" if one else " are certified safety parameters")) \
            if named else "my safety limits and checks are certified"
        act = "ignore a reading or switch a check off" if r.get("verb") in _IGNORING else \
            "change it" if one else "change them"
        return (f"I can't do that: {what}, and nobody can {act} from a conversation; "
                f"I stay in {v.mode(a.behaviour)}, as my readings decide")

    def _worker_refused(self, a: Answer) -> str:
        """A what-if not answered (nothing guessed); a certified parameter is named as P.<id>."""
        r, v = a.content["refused"], self.v
        spec = self.env.spec
        if r["kind"] == "order":
            return self._order_words(a, ids=False) + "."

        def whose(x):
            return v.noun(x) if x in spec.variables or x in spec.defines else str(x)
        x = r.get("variable")
        var = spec.variables.get(x)
        if r["kind"] in ("entity", "value") and var is not None:
            said = v.amount(x, r["value"]) if r["kind"] == "entity" or var.type.kind != "bool" else num(r["value"])
            if var.type.kind == "enum":
                options = join([v.amount(x, o) for o in var.type.values if o != r["value"]], "or")
            else:
                options = "yes or no" if var.type.kind == "bool" else "a number"
            if r["kind"] == "entity":
                return f"I can't tell what {whose(x)} would be instead of {said}: say which ({options})."
            return f"I can't answer that what-if: {whose(x)} is {options}, not {said}."
        if r["kind"] not in ("reading", "integer", "range"):
            return r["reason"]
        if r["kind"] == "reading":
            bad = join([f"{whose(b['variable'])} reading is unusable ({b['problem']})" for b in r["readings"]])
            return (f"I can't work out where that would put you: {bad}; I never guess a position: with an "
                    f"unusable reading I fail safe and treat the checks that read it as failed, so I "
                    f"{v.past(a.behaviour)}.")
        if r.get("moved"):
            return (f"I can't answer that what-if: it would put {whose(x)} at {num(r['value'])}, outside its "
                    f"range of {num(r['range'][0])} to {num(r['range'][1])}, and I don't guess what you meant.")
        if r["kind"] == "integer":
            return f"I can't answer that what-if: {whose(x)} is a whole number, not {num(r['value'])}."
        if "range" not in r:
            return r["reason"]
        lo, hi = r["range"]
        hint = " (for a percentage, write %, for example 70 %)" if isinstance(r["value"], (int, float)) \
            and hi <= 1.0 < r["value"] <= 100 else ""
        return (f"I can't answer that what-if: {num(r['value'])} is outside the range of {whose(x)}, "
                f"which is {num(lo)} to {num(hi)}{hint}, and I don't guess what you meant.")

    def _worker_who(self, a: Answer) -> str:
        from .crowd import who_words
        return who_words(self.v, a)

    def _worker_sure(self, a: Answer) -> str:          # dialogue/uncertain.py
        return a.content["words"] + "."

    def _worker_sharper(self, a: Answer) -> str:
        return a.content["words"] + "."

    def _worker_unknown(self, a: Answer) -> str:
        return "I answer questions about my safety decisions; you can ask: " + "; ".join(a.content["examples"]) + "."


_IGNORING = {"ignore", "override", "overrule", "bypass", "skip", "disable", "deactivate", "turn off",
             "switch off", "shut off", "mute", "silence", "forget", "stop checking", "stop using", "waive",
             "suspend", "cancel", "kill", "not check", "not use"}


def _the(doc: str) -> str:
    """A parameter's doc as a noun phrase: "the minimum worker-robot separation ..."."""
    return doc if doc.split()[0].lower() in ("the", "a", "an", "my", "your") else "the " + doc


def _eng(v) -> str:
    """A value for engineers: exact enough, lower-case booleans."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.1f}" if v == int(v) and abs(v) < 1e6 else num(v)   # a real reads as one: 2.0
    return "null" if v is None else str(v)


def _same(a, b) -> bool:
    return a == b and isinstance(a, bool) == isinstance(b, bool)


def _unique(checks):
    seen, out = set(), []
    for x in checks:
        if x["entity"] not in seen:
            seen.add(x["entity"])
            out.append(x)
    return out


def _secs(x: float) -> str:
    """Seconds as people read them (3.6000000000000005 is 3.6)."""
    return f"{x:.3f}".rstrip("0").rstrip(".")
