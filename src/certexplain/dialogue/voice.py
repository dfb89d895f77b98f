"""How one envelope speaks: behaviour forms, whose a reading is, values with their units, facts
as clauses, and each constraint's `says` as a Clause of the right style.

Everything comes from the spec and its lexicon (declared forms first, derived ones after):
no group, behaviour or variable name of any particular envelope is known here."""
from __future__ import annotations

import re
from functools import cached_property

from ..ir import Walker
from ..ir.nodes import SYMBOL
from ..state import reading_problem
from ..template import placeholders, render
from .grammar import Clause, detect_style, is_verb_phrase, join, num, past, split_tail
from .lexicon import Lexicon

_POSSESSIVE = {"you": "your", "me": "my", "the": "the"}
_HIDDEN_UNITS = {"", "1", "-", "dimensionless"}
_CMP_WORDS = {"ge": "at least", "gt": "more than", "le": "at most", "lt": "less than",
              "eq": "equal to", "ne": "not equal to"}
_YOU_MUST = re.compile(r"^you (must|need to|have to|should)( not| never)? ", re.I)
_FLIP = {"ge": "le", "gt": "lt", "le": "ge", "lt": "gt", "eq": "eq", "ne": "ne"}


_MEMBER_FIELD = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\[([^\[\]]+)\]\.([A-Za-z_][A-Za-z0-9_]*)")


class Voice:
    """Words for one envelope and its lexicon."""

    def __init__(self, env, lex: Lexicon):
        self.env, self.lex, self.spec = env, lex, env.spec
        self._define_of = {node: name for name, node in self.spec.defines.items()}

    # behaviours ------------------------------------------------------------------------
    def name(self, b: str) -> str:
        """A noun for the behaviour: "manual-follow", "safe stop"."""
        return self.lex.forms.get(b, {}).get("name") or b.replace("_", " ")

    def verb(self, b: str) -> str:
        """A verb phrase: "pause", "slow down", else "switch to <name>"."""
        forms = self.lex.forms.get(b, {})
        if "verb" in forms:
            return forms["verb"]
        n = self.name(b)
        return n if is_verb_phrase(n) else f"switch to {n}"

    def past(self, b: str) -> str:
        """The simple past: "stopped", "switched to manual-follow"."""
        return self.lex.forms.get(b, {}).get("said") or past(self.verb(b))

    def mode(self, b: str) -> str:
        n = self.name(b)
        return n if n.endswith("mode") else f"{n} mode"

    # readings ----------------------------------------------------------------------------
    def noun(self, v: str) -> str:
        """ "your distance", "my visibility confidence", "the door interlock"."""
        member = _MEMBER_FIELD.fullmatch(v)
        if member and member.group(1) in (getattr(self.spec, "collections", None) or {}):
            return f"{member.group(2)}'s {member.group(3).replace('_', ' ')}"   # "ana's x"
        words = self.lex.variable_name(v)
        if words.split(" ", 1)[0].lower() in ("the", "my", "your", "a", "an"):
            return words
        return f"{_POSSESSIVE[self.lex.owner(v)]} {words}"

    def unit(self, v: str) -> str | None:
        """The unit to print after a value of `v` (None when dimensionless or unknown)."""
        w = self.lex.variables.get(v)
        u = w.unit if w and w.unit else None
        if u is None and v in self.spec.variables:
            u = self.spec.variables[v].unit
        elif u is None and v.startswith("P.") and v[2:] in self.spec.parameters:
            u = self.spec.parameters[v[2:]].unit
        elif u is None and v in self.spec.defines:
            u = self._define_units.get(v)
        return None if u is None or u.strip() in _HIDDEN_UNITS else u.strip()

    @cached_property
    def _nouns(self) -> frozenset:
        """Words this envelope uses as names: its variables' short names and first words."""
        out = set()
        for v in list(self.spec.variables) + list(self.spec.defines):
            out.add(v.split(".")[-1].split("_")[0])
            out.update(w.split()[0].lower() for w in (self.lex.variables[v].words if v in self.lex.variables else ()))
        return frozenset(out)

    @cached_property
    def _define_units(self) -> dict[str, str]:
        from ..units import LITERAL, UnitWalker
        out = {}
        for name, node in self.spec.defines.items():
            try:
                u = UnitWalker(self.spec).walk(node)
            except Exception:                   # an unusual expression: print no unit
                continue
            if u is not None and u is not LITERAL:
                out[name] = str(u)
        return out

    def amount(self, v: str, value) -> str:
        """A value of `v` in words: "1.2 m", "30 %", "the forklift", "yes"."""
        var = self.spec.variables.get(v)
        if var is not None and var.type.kind == "enum" and isinstance(value, str):
            return self.lex.value_name(v, value)
        u = self.unit(v) if not isinstance(value, bool) else None
        return num(value) + (f" {u}" if u else "")

    def fact(self, v: str, value) -> str:
        """A reading as a clause: "you are on my right", "the door is open", "my speed is 0.4 m/s"."""
        w = self.lex.variables.get(v)
        var = self.spec.variables.get(v)
        if isinstance(value, bool) and w and (w.true if value else w.false):
            return w.true if value else w.false
        if w and w.says:
            return render(w.says, {"value": self.amount(v, value)})
        if isinstance(value, bool):
            return self._bool_fact(v, value)
        if var is not None and var.type.kind == "enum" and value == "none":
            return f"there is no {self.lex.variable_name(v)}"
        noun = self.noun(v)
        last = noun.split()[-1]
        be = "are" if last.endswith("s") and not last.endswith(("ss", "us", "is")) else "is"
        return f"{noun} {be} {self.amount(v, value)}"

    def _bool_fact(self, v: str, value: bool) -> str:
        doc = self.spec.variables[v].doc.strip().rstrip(".") if v in self.spec.variables else ""
        if doc and detect_style(doc) == "statement":
            words = doc.split(" ")
            for i, word in enumerate(words):
                if word in ("is", "are", "was", "were", "can", "must", "will", "has", "have"):
                    return doc if value else " ".join(words[:i + 1] + ["not"] + words[i + 1:])
        return f"{self.noun(v)} is {'on' if value else 'off'}"

    def gone(self, v: str, before) -> str:
        """ "the forklift is gone" when an enum leaves a named value for "none"."""
        if isinstance(before, str) and before != "none":
            return f"{self.lex.value_name(v, before)} is gone"
        return self.fact(v, "none")

    def bad_reading(self, cid: str, values: dict) -> str | None:
        """ "my visibility reading is unusable (missing), so I treat that check as failed"."""
        for v in sorted(self.spec.constraints[cid].variables, key=list(self.spec.variables).index):
            problem = reading_problem(self.spec.variables[v], values.get(v))
            if problem:
                return (f"{self.noun(v)} reading is unusable ({problem}), "
                        "so I treat that check as failed")
        return None

    # constraints ---------------------------------------------------------------------------
    def says(self, cid: str, values: dict) -> str:
        """The constraint's `says` with values in words (no True/False), or its condition
        in words when it has none."""
        c = self.spec.constraints[cid]
        if not c.says:
            return self.condition_words(c.holds)
        if getattr(c, "binders", None) and self.spec.layout is None:
            from ..members import say_values        # {w}: the binding member, {w.f} its field
            values = say_values(self.env, cid, values)
        return render(c.says, self.word_values(c.says, values))

    def word_values(self, template: str, values: dict) -> dict:
        out = {}
        for name, _ in placeholders(template):
            v = values.get(name)
            var = self.spec.variables.get(name)
            if isinstance(v, bool):
                v = num(v)
            elif var is not None and var.type.kind == "enum" and isinstance(v, str):
                v = self.lex.value_name(name, v)
            out[name] = v
        return out

    def clause(self, cid: str, values: dict) -> Clause:
        head, tail = split_tail(self.says(cid, values))
        style = self.lex.style(cid) or (detect_style(head, self._nouns) if self.spec.constraints[cid].says
                                        else "condition")
        if style == "statement":                    # "you must be guiding me" asks the listener
            m = _YOU_MUST.match(head)
            if m:
                style, head = "instruction", {None: "", " not": "do not ", " never": "never "}[m.group(2)] + head[m.end():]
        return Clause(style, head, tail)

    def clauses(self, cids, values: dict) -> list[Clause]:
        """The clauses of several constraints for one sentence: a parenthesis that repeats
        the one before it ("(you are 9.4 m away)") is said once, at the end."""
        out = [self.clause(c, values) for c in cids]
        return [Clause(c.style, c.head, "" if i + 1 < len(out) and out[i + 1].tail == c.tail else c.tail)
                for i, c in enumerate(out)]

    def reason(self, cid: str, values: dict) -> str:
        """Why a violated constraint stops a behaviour, in its own `says` words."""
        return self.bad_reading(cid, values) or self.clause(cid, values).reason()

    def threshold(self, cid: str, values: dict) -> str:
        """ "my visibility confidence dropped below the required threshold (0.35; it must be at
        least 0.4)" for a reading compared with a certified limit, when the lexicon names the
        reading (or the constraint has no `says`); else the reason in the `says` words."""
        bad = self.bad_reading(cid, values)
        if bad:
            return bad
        cmp = self.comparison(cid)
        named = cmp is not None and (cmp[0] in self.lex.variables or not self.spec.constraints[cid].says)
        if not named or cmp[1] in ("eq", "ne"):      # the envelope's own words, unless the lexicon names the reading
            return self.reason(cid, values)
        name, op, par = cmp
        limit = self.spec.parameters[par[2:]].value
        v = self.amount(name, values.get(name))
        p = self.amount(par, limit) if self.unit(par) or not self.unit(name) else self.amount(name, limit)
        if op in ("ge", "gt"):
            return f"{self.noun(name)} dropped below the required threshold ({v}; it must be at least {p})"
        return f"{self.noun(name)} is above the allowed limit ({v}; it must be at most {p})"

    def comparison(self, cid: str) -> tuple[str, str, str] | None:
        """(reading, op, "P.name") when the constraint compares one reading with a parameter."""
        n = self.spec.constraints[cid].holds
        if n.op not in _FLIP or len(n.args) != 2:
            return None
        a, b = n.args
        op = n.op
        if a.op == "param" and b.op != "param":
            a, b, op = b, a, _FLIP[op]
        if b.op != "param":
            return None
        name = a.value if a.op == "var" else self._define_of.get(a)
        return (name, op, f"P.{b.value}") if name else None

    def requests(self, cids, values: dict) -> str:
        """ "please stay within 1 m on my right side and keep at least 0.5 m from me", and for
        statements "make sure that both curtains are clear"."""
        clauses = self.clauses(cids, values)
        asks = [c.request() for c in clauses if c.style == "instruction"]
        sure = [c.condition() for c in clauses if c.style != "instruction"]
        parts = (["please " + join(asks)] if asks else []) + \
            [("and " if asks else "please ") + "make sure that " + join(sure)] * bool(sure)
        return ("; " if asks and sure else "").join(parts)

    def cause_template(self, cids, values: dict) -> str:
        """The lexicon's cause for the first of `cids` whose template can be filled ("")."""
        for cid in cids:
            tpl = self.lex.causes.get(cid)
            if tpl and not self.bad_reading(cid, values) and \
                    all(values.get(u) not in (None, "none") for u, _ in placeholders(tpl)):
                return render(tpl, self.word_values(tpl, values))
        return ""

    def distance(self, state: dict) -> tuple[str, float] | None:
        """(who moves, distance) between the lexicon's moving point and its anchor in `state`."""
        mover = next((a for a in self.lex.actions.values() if a.move is not None), None)
        if mover is None:
            return None
        try:
            (px, py), (ax, ay) = mover.move, mover.anchor
            ax, ay = (state[a] if isinstance(a, str) else a for a in (ax, ay))
            d = ((state[px] - ax) ** 2 + (state[py] - ay) ** 2) ** 0.5
        except (KeyError, TypeError):
            return None
        owner = self.lex.groups.get(px.split(".")[0], "the")
        who = {"you": "you", "me": "I"}.get(owner, "the " + px.split(".")[0])
        return who, d

    def moved(self) -> set[str]:
        mover = next((a for a in self.lex.actions.values() if a.move is not None), None)
        return set(mover.move) if mover is not None else set()

    def state_words(self, changed, state: dict, before: dict | None = None, tense: str = "are") -> list[str]:
        """The readings `changed` in `state` as clauses; a moved point is one distance
        ("you are 2.1 m away"), an enum left for "none" is gone."""
        out, moved = [], self.moved() & set(changed)
        if moved:
            dist = self.distance(state)
            if dist is not None:
                who, d = dist
                be = {"are": "am" if who == "I" else "are" if who == "you" else "is",
                      "were": "was" if who == "I" or who.startswith("the ") else "were"}[tense]
                out.append(f"{who} {be} {num(round(d, 2))} m away")
        for v in changed:
            if v in moved and out:
                continue
            value = state.get(v)
            if before is not None and value == "none" and v in self.spec.variables \
                    and self.spec.variables[v].type.kind == "enum":
                out.append(self.gone(v, before.get(v)))
            elif reading_problem(self.spec.variables[v], value) if v in self.spec.variables else value is None:
                out.append(f"{self.noun(v)} reading is unusable")
            else:
                out.append(self.fact(v, value))
        return out

    def condition_words(self, node) -> str:
        """A condition without a `says`, read aloud: "separation at least 1.5 m"."""
        return _Reader(self).walk(node)

    # entities -----------------------------------------------------------------------------
    def cause(self, cids, values: dict) -> str:
        """What made the readings so: the lexicon's cause template, else the named entities
        present among what the constraints read or are about ("" when nothing is named)."""
        cids = [c for c in cids if not self.bad_reading(c, values)]
        told = self.cause_template(cids, values)
        if told:
            return told
        read = {}
        for cid in cids:
            c = self.spec.constraints[cid]
            for a in list(c.about) + sorted(c.variables):
                if a in self.spec.variables and a in values:
                    read[a] = values[a]
        return join([e.name for e in self.lex.entities_in(read) if not e.generic])


class _Reader(Walker):
    """An IR condition in words, for constraints that have no `says`."""
    name = "words"

    def __init__(self, voice: Voice):
        super().__init__()
        self.v = voice

    def walk(self, root):
        for node, name in self.v._define_of.items():        # a definition is said by its name
            self.memo.setdefault(id(node), self.v.lex.variable_name(name))
        return super().walk(root)

    def handler(self, op):
        fn = getattr(self, "walk_" + op, None)
        if fn is not None:
            return fn
        if op in SYMBOL:
            return lambda n, *a: f" {SYMBOL[op]} ".join(a)
        return lambda n, *a: f"{op}({', '.join(a)})"

    def walk_var(self, n):
        return self.v.lex.variable_name(n.value)

    def walk_param(self, n):
        return self.v.amount(f"P.{n.value}", self.v.spec.parameters[n.value].value)

    def walk_const(self, n):
        return num(n.value) if not isinstance(n.value, str) else n.value.replace("_", " ")

    def _cmp(self, n, a, b):
        return f"{a} {_CMP_WORDS[n.op]} {b}"

    walk_ge = walk_gt = walk_le = walk_lt = walk_eq = walk_ne = _cmp

    def walk_and(self, n, *a):
        return join(a)

    def walk_or(self, n, *a):
        return join(a, "or")

    def walk_not(self, n, a):
        return f"not {a}"

    def walk_implies(self, n, a, b):
        return f"{b} when {a}"

    def walk_neg(self, n, a):
        return f"-{a}"

    def walk_pow(self, n, a):
        return f"{a}^{n.value}"

    def walk_ite(self, n, c, a, b):
        return f"{a} if {c}, else {b}"
