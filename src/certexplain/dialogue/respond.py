"""Answers in words for a role: `worker` (short, plain words, no ids) or `engineer`
(constraint ids, values, margins, the named P entries, the envelope digest)."""
from __future__ import annotations

from ..template import render
from .answer import Answer

ROLES = ("worker", "engineer")


def _n(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.2f}".rstrip("0").rstrip(".") if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


class Speaker:
    """Renders answers for one envelope and lexicon."""

    def __init__(self, env, lex):
        self.env, self.lex = env, lex

    # pieces -------------------------------------------------------------------
    def says(self, cid: str, values: dict) -> str:
        return self.env.says(cid, None, values)

    def bad_reading(self, cid: str, values: dict) -> str | None:
        """'my visibility reading is unusable (missing)' when the constraint reads a bad value."""
        from ..state import reading_problem
        spec = self.env.spec
        for v in spec.constraints[cid].variables:
            problem = reading_problem(spec.variables[v], values.get(v))
            if problem:
                own = "my " if spec.variables[v].group in ("robot", "env") else "your "
                return (f"{own}{self.lex.variable_name(v)} reading is unusable ({problem}), "
                        "so I treat that check as failed")
        return None

    def threshold(self, cid: str, values: dict) -> str:
        """'my visibility confidence dropped below the required threshold (0.35, needs 0.4)'."""
        bad = self.bad_reading(cid, values)
        if bad:
            return bad
        c = self.env.spec.constraints[cid]
        n = c.holds
        if n.op in ("ge", "gt", "le", "lt") and len(n.args) == 2 and n.args[0].op == "var" \
                and n.args[1].op == "param":
            var, par = n.args[0].value, n.args[1].value
            words = self.lex.variable_name(var)
            own = "my " if self.env.spec.variables[var].group in ("robot", "env") else "your "
            v, p = values.get(var), self.env.spec.parameters[par].value
            if n.op in ("ge", "gt"):
                return f"{own}{words} dropped below the required threshold ({_n(v)}; it must be at least {_n(p)})"
            return f"{own}{words} is above the allowed limit ({_n(v)}; it must be at most {_n(p)})"
        return self.reason(cid, values)

    def reason(self, cid: str, values: dict) -> str:
        """The `says` sentence as a reason: an instruction becomes 'I need you to ...'."""
        bad = self.bad_reading(cid, values)
        if bad:
            return bad
        text = self.says(cid, values)
        first = text.split(" ", 1)[0].lower()
        return text if first in ("my", "i", "you", "your", "the", "it", "we", "there") else f"I need you to {text}"

    def cause(self, cids, values: dict, facts: dict) -> str:
        """Why the reading is what it is, from the lexicon's causes or the entities present;
        nothing for a constraint failed by an unusable reading (there is no reading to explain)."""
        cids = [c for c in cids if not self.bad_reading(c, values)]
        if not cids:
            return ""
        for cid in cids:
            tpl = self.lex.causes.get(cid)
            if tpl:
                names = {k: (self.lex.value_name(k, v) if k in self.env.spec.variables
                             and self.env.spec.variables[k].type.kind == "enum" else v)
                         for k, v in values.items()}
                from ..template import placeholders
                used = [n for n, _ in placeholders(tpl)]
                if all(values.get(u) not in (None, "none") for u in used):
                    return render(tpl, names)
        ents = [e.name for e in self.lex.entities_in(facts) if e.words or "=" not in e.id]
        return ("because of " + _join(ents)) if ents else ""

    def engineer_head(self, a: Answer) -> str:
        env = self.env
        t = f"t={a.t:g}" if a.t is not None else "t=?"
        return f"[{t} decision={a.behaviour} | envelope {env.id} {env.version} sha256:{env.digest[:12]}]"

    def constraint_line(self, cid: str, values: dict, margin: float) -> str:
        c = self.env.spec.constraints[cid]
        reads = [f"{v}={_n(values.get(v))}" for v in self.env.spec.variables if v in c.variables]
        reads += [f"{d}={_n(values[d])}" for d in self.env.spec.defines if d in c.about and d in values]
        params = [f"P.{p}={_n(self.env.spec.parameters[p].value)}" for p in sorted(c.parameters)]
        state = "holds" if margin >= 0 else "VIOLATED"
        m = f"margin {margin:+.3g}" if margin != float("-inf") else "margin undefined (bad reading: fail-safe)"
        return f"{cid}: {c.text} -> {state}, {m} ({', '.join(reads + params)})"

    # intents ------------------------------------------------------------------
    def text(self, a: Answer, role: str) -> str:
        if "ask_back" in a.content:
            return a.content["ask_back"]
        if "refused" in a.content:
            body = self._refused(a, role)
            return f"{self.engineer_head(a)} {body}" if role == "engineer" else body
        fn = getattr(self, "_" + a.intent)
        body = fn(a, role)
        return f"{self.engineer_head(a)} {body}" if role == "engineer" else body

    def _why(self, a: Answer, role: str) -> str:
        c, lex = a.content, self.lex
        values, focus = c["values"], c["focus"]
        said = lex.behaviour_said(a.behaviour)
        lead = ""
        note = c.get("note") or {}
        if "not_done" in note:
            lead = f"I did not {lex.behaviour_name(note['not_done'])} then. "
        elif "moved_from" in note:
            lead = (f"(You mean t = {a.t:g}; at t = {note['moved_from']:g} I am in "
                    f"{lex.behaviour_name(note['now'])}.) ") if role == "engineer" else \
                   f"Earlier, at t = {a.t:g}: "
        if role == "engineer":
            parts = [f"why {a.behaviour} (candidate {c['candidate']}): binding "
                     f"{', '.join(c['binding']) or '(none: the candidate is permitted)'}; "
                     f"active {', '.join(c['active']) or '(none)'}."]
            show = a.constraints if c["level"] >= 1 else focus
            parts += [self.constraint_line(x, values, c["margins"][x]) + "." for x in show]
            if c["causes"]:
                parts.append("context: " + ", ".join(f"{k}={_n(v)}" for k, v in c["causes"].items()) + ".")
            if c["level"] >= 2:
                parts.append(self._sufficient(c, role))
            return lead + " ".join(parts)
        if not c["binding"] and c["level"] == 0:
            held = "; ".join(self.says(x, values) for x in focus)
            plan = "you asked me to" if c.get("request") == a.behaviour else "it is my normal task"
            return lead + (f"I {said}: {plan}, and everything it needs holds"
                           + (f" ({held})." if held else "."))
        if c["level"] == 0:
            reasons = " and ".join(self.threshold(x, values) for x in focus)
            why = self.cause(focus, values, c["causes"])
            return lead + f"I {said} because {reasons}" + (f", due to {why}." if why and not why.startswith("because")
                                                           else f", {why}." if why else ".")
        if c["level"] == 1:
            out = []
            for x in a.constraints:
                m = c["margins"][x]
                flag = self.env.spec.constraints[x].holds.op in ("var", "not", "eq", "ne", "and", "or")
                out.append(f"{self.says(x, values)}: " + (("met" if m >= 0 else "not met") if flag else
                           f"fine, {_n(m)} to spare" if m >= 0 else f"short by {_n(abs(m))}"))
            return lead + "In numbers: " + "; ".join(out) + "."
        return lead + self._sufficient(c, role)

    def _sufficient(self, c: dict, role: str) -> str:
        r = c.get("sufficient_reason")
        if not r:
            return "I have nothing simpler to add: the readings above are the whole reason."
        if role == "engineer":
            tag = "minimal " if c.get("sufficient_minimal") else ""
            return ("sufficient reason (" + tag + "z3-checked): " + ", ".join(f"{k}={_n(v)}" for k, v in r.items())
                    + " - every state agreeing on these is decided the same way.")
        return ("These readings alone are enough for my decision, whatever else changes: "
                + ", ".join(f"{self._var_words(k)} {_n(v)}" for k, v in r.items()) + ".")

    def _var_words(self, v: str) -> str:
        spec = self.env.spec
        if v in spec.variables:
            return ("your " if spec.variables[v].group == "human" else "my ") + self.lex.variable_name(v)
        return self.lex.variable_name(v) if v in spec.defines else v

    def _clarify(self, a: Answer, role: str) -> str:
        c, lex = a.content, self.lex
        values = c["values"]
        if c["verdict"] is None:
            ps = c["parameters"]
            if role == "engineer":
                return "; ".join(f"{k} = {_n(v)} ({self.env.spec.parameters[k[2:]].doc})" for k, v in ps.items()) \
                    + "; in " + ", ".join(f"{x}: {self.env.spec.constraints[x].text}" for x in c["focus"]) + "."
            return " ".join(f"The limit is {_n(v)}: {self.env.spec.parameters[k[2:]].doc}." for k, v in ps.items()) \
                or "I was talking about " + "; ".join(self.says(x, values) for x in c["focus"]) + "."
        checks = c["checks"]
        if role == "engineer":
            facts = ", ".join(f"{x['variable']}={_n(x['actual'])} (asked {x['expected']}"
                              f"{', in C_t' if x['relevant'] else ', not read by ' + ','.join(c['focus'])})"
                              for x in checks)
            return f"{c['verdict']}: {facts}; constraints {', '.join(a.constraints)}."
        if c["verdict"] == "yes":
            why = self.cause(c["focus"], values, {x["variable"]: x["actual"] for x in checks})
            names = _join([x["name"] for x in _unique(checks)])
            reading = _reading(self.env, c["focus"])
            lead = f"Yes. {_cap(why)}." if why and not why.startswith("because") else f"Yes: {names}."
            return lead + (f" That lowered my {lex.variable_name(reading)}." if reading else "")
        bits = []
        for x in checks:
            if x["actual"] != x["expected"]:
                bits.append(f"it was {lex.value_name(x['variable'], x['actual'])}, not {x['name']}")
            elif not x["relevant"]:
                bits.append(f"{x['name']} was there, but it is not why I {lex.behaviour_said(a.behaviour)}")
            else:
                bits.append(f"{x['name']}, yes")
        return ("Partly: " if c["verdict"] == "partly" else "No: ") + "; ".join(bits) + "."

    def _why_not(self, a: Answer, role: str) -> str:
        c, lex = a.content, self.lex
        wn, values, b = c["why_not"], c["values"], c["behaviour_asked"]
        name = lex.behaviour_name(b)
        if role == "engineer":
            if wn["permitted"]:
                return f"{b} is permitted: all of {', '.join(self.env.spec.behaviours[b].requires) or '(nothing)'} hold."
            lines = [self.constraint_line(v["constraint"], values, c["margins"][v["constraint"]]) for v in wn["violated"]]
            tail = {True: "fixable by actionable variables", False:
                    f"not fixable: blocking cores {wn['blocking_cores']}", None: "fixability unknown"}[wn["fixable"]]
            return f"why not {b}: " + "; ".join(lines) + f"; {tail}."
        if wn["permitted"]:
            extra = "" if a.behaviour == b else " - ask me to, and I will."
            return f"I can {name}: everything it needs holds{extra}" + ("" if extra else ".")
        viol = [v["constraint"] for v in wn["violated"]]
        why = self.cause(viol, values, {k: values.get(k) for k in values})
        txt = f"I can't {name} because " + " and ".join(self.threshold(x, values) for x in viol)
        txt += f", due to {why}." if why and not why.startswith("because") else "."
        if wn["fixable"] is False:
            txt += " Nothing you can do changes that right now."
        elif wn["fixable"]:
            txt += " That can change: ask me \"what if ...?\"."
        return txt

    def _what_if(self, a: Answer, role: str) -> str:
        c, lex = a.content, self.lex
        ch = c["changes"]
        values = c["values"]
        if role == "engineer":
            changes = ", ".join(f"{k}: {_n(v['from'])} -> {_n(v['to'])}" for k, v in ch.items()) or "(none)"
            txt = f"S' = S with {changes}; env.decide(S') = {c['hypothetical_behaviour']}"
            if c["hypothetical_binding"]:
                txt += f" (binding {', '.join(c['hypothetical_binding'])})"
            if c["target"]:
                txt += f"; target {c['target']} permitted in S': {c['target_permitted']}"
                cf = c.get("counterfactual")
                if cf:
                    txt += (f"; counterfactual {cf.get('status')}"
                            + (f" cost {_n(cf['cost'])}" if cf.get("cost") is not None else "")
                            + ": " + (", ".join(f"{k}: {_n(v['from'])} -> {_n(v['to'])}"
                                                for k, v in cf.get("changes", {}).items()) or "-"))
                if c.get("why_not"):
                    txt += "; violated " + ", ".join(v["constraint"] for v in c["why_not"]["violated"])
            conds = ", ".join(self.constraint_line(x, values, c["margins"][x]) for x in c["conditions"])
            if c["feasible"] and conds:
                txt += f". To keep: {conds}"
            return txt + ". P unchanged."
        self._base = a_state(c)
        hypo = self._change_words(ch)
        if c["target"]:
            name = lex.behaviour_name(c["target"])
            if c["feasible"]:
                hypo_state = {**a_state(c), **{k: v["to"] for k, v in ch.items()}}
                vals = self.env.values(hypo_state)
                m = self.env.margins(hypo_state)
                own = set(c.get("own_vars", ()))
                conds = [x for x in c["conditions"] if not self.env.spec.constraints[x].variables <= own]
                need = [self.says(x, vals) for x in conds if not m[x] >= 0]     # to change in S'
                keep = [self.says(x, vals) for x in conds if m[x] >= 0]         # to keep
                tail = f", as long as you {_join(keep)}." if keep else "."
                if c["target_permitted"] or not need:
                    lead = f"if {hypo}" if ch else "as things are"
                    return f"Yes: {lead}, I can switch to {name}" + tail
                return f"If you {_join(need)}, I can switch to {name} mode" + tail
            cf = c.get("counterfactual") or {}
            if cf.get("status") == "unknown":
                bad = [f"{self.lex.variable_name(e['variable'])}: {e['problem']}" for e in cf.get("input_errors") or []]
                why = ("a reading it needs is unusable (" + "; ".join(bad) + ")") if bad else "I could not work it out in time"
                return f"I can't tell whether I could switch to {name}: {why}."
            wn = c.get("why_not") or {"violated": []}
            viol = [v["constraint"] for v in wn["violated"]]
            return f"No: even if {hypo}, I could not switch to {name}: " + \
                " and ".join(self.reason(x, values) for x in viol) + "."
        now = lex.behaviour_name(c["before"])
        then = lex.behaviour_name(c["hypothetical_behaviour"])
        why = ""
        if c["hypothetical_binding"]:
            why = ", because " + " and ".join(self.reason(x, values) for x in c["hypothetical_binding"])
        if c["hypothetical_behaviour"] == c["before"]:
            return f"If {hypo}, I would stay in {then}{why}."
        return f"If {hypo}, I would switch from {now} to {then}{why}."

    def _change_words(self, ch: dict) -> str:
        env, lex = self.env, self.lex
        out = []
        moved = [k for k in ch if env.spec.variables.get(k) and env.spec.variables[k].group == "human"
                 and k.split(".")[-1] in ("x", "y")]
        if moved:
            out.append(self._moved_words(ch))
        for k, v in ch.items():
            if k in moved:
                continue
            var = env.spec.variables[k]
            if var.type.kind == "bool" and var.group == "human":
                out.append(("you are " if v["to"] else "you stop ") + lex.variable_name(k))
            elif var.type.kind == "enum" and var.group == "human":
                out.append(f"you are on my {v['to']}" if k.endswith("side") else f"you are at {lex.value_name(k, v['to'])}")
            elif var.type.kind == "enum" and v["to"] == "none":
                out.append(f"{lex.value_name(k, v['from'])} were gone")
            else:
                out.append(f"my {lex.variable_name(k)} were {_n(v['to'])}")
        return _join(out) or "nothing changes"

    def _moved_words(self, ch: dict) -> str:
        """'you were 4.1 m away (now 2.1 m)' when the worker's position changes."""
        lex = self.lex
        mover = next((x for x in lex.actions.values() if x.move is not None), None)
        if mover is None:
            return "you moved"
        (px, py), (ax, ay) = mover.move, mover.anchor
        before = {k: v["from"] for k, v in ch.items()}
        after = {k: v["to"] for k, v in ch.items()}
        try:
            import math
            d0 = math.hypot(before[px] - self._base[ax], before[py] - self._base[ay])
            d1 = math.hypot(after[px] - self._base[ax], after[py] - self._base[ay])
        except (KeyError, TypeError):
            return "you moved"
        return f"you were {_n(round(d1, 1))} m away (now {_n(round(d0, 1))} m)"

    def _command(self, a: Answer, role: str) -> str:
        c, lex = a.content, self.lex
        b = c["requested"]
        name = lex.behaviour_name(b)
        values = c["values"]
        if role == "engineer":
            head = f"request {b} -> env.decide = {a.decision.behaviour}"
            if c["accepted"]:
                keep = "; ".join(self.constraint_line(x, values, c["margins"][x]) for x in self.env.spec.behaviours[b].requires)
                return f"{head}. Requirements hold: {keep}."
            lines = [self.constraint_line(v["constraint"], values, c["margins"][v["constraint"]]) for v in c["why_not"]["violated"]]
            return f"{head}: refused; violated {'; '.join(lines)}."
        if c["accepted"]:
            if a.decision.candidate == b and c["conditions"]:
                conds = [self.says(x, values) for x in c["conditions"]]
                return f"Switching to {name}. Please keep to this: " + "; ".join(conds) + "."
            return f"Switching to {name}."
        viol = [v["constraint"] for v in c["why_not"]["violated"]]
        return (f"I can't switch to {name} yet: " + " and ".join(self.reason(x, values) for x in viol)
                + f". I {lex.behaviour_said(a.decision.behaviour)} instead.")

    def _status(self, a: Answer, role: str) -> str:
        c, lex = a.content, self.lex
        values = c["values"]
        if role == "engineer":
            txt = (f"decision {a.behaviour}, candidate {c['candidate']}, request {c['request']}, "
                   f"binding {', '.join(c['binding']) or '-'}, active {', '.join(c['active']) or '-'}")
            if c["asked"]:
                txt += "; " + ", ".join(f"{k}={_n(values[k])}" for k in c["asked"])
            return txt + "."
        when = f"At t = {a.t:g} s" if a.t else "Now"
        txt = f"{when} I have {lex.behaviour_said(a.behaviour)}" if a.behaviour != self.env.spec.nominal \
            else f"{when} I {lex.behaviour_name(a.behaviour)} normally"
        if c["binding"]:
            txt += " because " + " and ".join(self.threshold(x, values) for x in c["binding"])
        txt += "."
        for k in c["asked"]:
            txt += f" {_cap(lex.variable_name(k))}: {_n(values[k])}" + (
                f" {self.env.spec.variables[k].unit}" if k in self.env.spec.variables and self.env.spec.variables[k].unit
                else " m" if k == "separation" else "") + "."
        return txt

    def _refused(self, a: Answer, role: str) -> str:
        """A what-if not answered (nothing guessed): the engineer gets the ids, the worker words;
        a certified parameter is named as P.<id> for both."""
        r = a.content["refused"]
        if role == "engineer" or r["kind"] == "parameter":
            return r["reason"]
        spec, lex = self.env.spec, self.lex

        def whose(v):
            return ("my " if spec.variables[v].group in ("robot", "env") else "your ") + lex.variable_name(v) \
                if v in spec.variables else str(v)
        if r["kind"] == "reading":
            bad = " and ".join(f"{whose(b['variable'])} reading is unusable ({b['problem']})" for b in r["readings"])
            return (f"I can't work out where that would put you: {bad}. I never guess a position: with an "
                    f"unusable reading I fail safe and treat the checks that read it as failed, so I "
                    f"{lex.behaviour_said(a.behaviour)}.")
        v = r.get("variable")
        if r["kind"] == "integer":
            return f"I can't answer that what-if: {whose(v)} is a whole number, not {_n(r['value'])}."
        if "range" in r:
            lo, hi = r["range"]
            hint = " (for a percentage, write %, e.g. 70 %)" if hi <= 1.0 < r["value"] <= 100 else ""
            return (f"I can't answer that what-if: {_n(r['value'])} is outside the range of {whose(v)}, "
                    f"which is {_n(lo)} to {_n(hi)}{hint}. I don't guess what you meant.")
        return r["reason"]

    def _unknown(self, a: Answer, role: str) -> str:
        return "I answer questions about my safety decisions. You can ask: " + "; ".join(a.content["examples"]) + "."


def a_state(c: dict) -> dict:
    """The state the what-if started from (the final state minus the counterfactual's extra)."""
    s = dict(c["final_state"])
    for k, v in c.get("extra_changes", {}).items():
        s[k] = v["from"]
    return s


def _reading(env, cids) -> str | None:
    for cid in cids:
        n = env.spec.constraints[cid].holds
        if n.op in ("ge", "gt", "le", "lt") and n.args and n.args[0].op == "var":
            return n.args[0].value
    return None


def _unique(checks):
    seen, out = set(), []
    for x in checks:
        if x["entity"] not in seen:
            seen.add(x["entity"])
            out.append(x)
    return out


def _join(items) -> str:
    items = [i for i in items if i]
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def _cap(s: str) -> str:
    return s[:1].upper() + s[1:]
