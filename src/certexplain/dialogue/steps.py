"""The hypothetical changes an utterance names ("step back 2 m", "x = 8", "the forklift leaves",
"the outfeed curtain is clear"), read by a table of patterns over its parts.

The utterance is cut into units - a lexicon mention, a number, or a word - each coded by one
letter (V variable, E entity, M move action, A set action, B behaviour, N number, W assignment
word, T true/false word, P pronoun, F "away", X a negation, o any other word). STEP_RULES are regular
expressions over that code, tried in order; what a rule reads is consumed."""
from __future__ import annotations

import re
from dataclasses import dataclass

from .lexicon import Lexicon
from .words import Quantity, stem, stems, tokens


@dataclass
class Mention:
    kind: str                 # behaviour | entity | variable | action
    keys: tuple[str, ...]     # what it can mean (several for an ambiguous phrase)
    start: int
    end: int


@dataclass
class Step:
    """One hypothetical change: an action (with an amount) or an assignment."""
    action: str | None = None
    amount: float | None = None
    var: str | None = None            # assignment target (a variable, or a definition)
    options: tuple[str, ...] = ()     # when the variable is ambiguous
    value: object = None
    clear: dict | None = None         # entity facts gone ("the forklift leaves", "the curtain is clear")
    facts: dict | None = None         # entity facts there ("someone is at the outfeed")
    unit: str | None = None           # the unit the value was given in ("%", "m")
    params: tuple[str, ...] = ()      # certified parameters named ("the minimum separation"): refused
    scale: float | None = None        # relative to the reading now: "twice as far", "doubled"
    delta: float | None = None        # "0.1 higher", "one more metre", "1 m closer"


ASSIGN_WORDS = {"=", "is", "was", "were", "to", "at", "of", "becomes", "became", "equals", "be", "went",
                "goes", "gets", "got", "dropped", "drops", "rose", "rises", "fell", "falls", "back", "up",
                "down", "only", "just", "set", "reaches", "reached", "had", "has", "around", "about",
                "exactly", "been", "still", "already", "now", "really", "improved", "improves", "increased",
                "increases", "decreased", "decreases", "climbed", "climbs", "sank", "sinks", "dipped", "dips",
                "changed", "changes", "jumped", "jumps", "lowered", "raised", "reduced", "went", "came",
                "stayed", "stays", "remained", "remains", "kept", "keeps", "held", "holds", "stood"}
TRUTH = {"true": True, "yes": True, "on": True, "false": False, "off": False}
PRONOUNS = {"it", "that", "they", "this"}
CLEAR = re.compile(r"\b(leav\w*|left|gone|go away|goes away|drive\w* (off|away)|clear\w*|no longer|out of|removed|"
                   r"not there|was not there|were not there|without|mov\w* away|mov\w* off|no)\b")
PRESENT = re.compile(r"\b(is|are|was|were|be|there|present|back|here|comes?|came|enters?|entered|"
                     r"arrives?|arrived|returns?|returned|shows? up|appears?|appeared)\b")


@dataclass
class Unit:
    code: str
    start: int                # token span
    end: int
    mention: Mention | None = None
    quantity: Quantity | None = None


class _Reading:
    """One utterance being read: its units, the steps found, and what the rules need."""

    def __init__(self, lex: Lexicon, toks: list[str], mentions: list[Mention], qty: list[Quantity]):
        self.lex, self.spec, self.toks = lex, lex.env.spec, toks
        self.units = _units(lex, toks, mentions, qty)
        self.steps: list[tuple[int, Step]] = []

    def clearable(self, facts: dict) -> bool:
        return all("none" in self.spec.variables[v].type.values for v in facts
                   if self.spec.variables[v].type.kind == "enum")

    def text(self, a: int, b: int) -> str:
        return " ".join(self.toks[max(0, a):max(0, b)])


# rules: each gets the reading and the matched units, returns a Step or None (nothing consumed)
def _assign(r: _Reading, us: list[Unit]) -> Step | None:
    """ "x = 8", "visibility were 0.7", "the zone is zone c", "the key is at teach", "the door is open"."""
    var, value = us[0].mention, us[-1]
    key = var.keys[0]
    opts = _options(r.lex, var, r.toks)
    if value.quantity is not None:
        q = value.quantity
        return Step(var=key, options=opts, value=q.value, unit=q.unit, params=qualified(r.lex, var, r.toks))
    enum = _enum_value(r.spec, key, r.toks[value.start:])
    if enum is not None:
        return Step(var=key, options=opts, value=enum)
    if value.code == "E":
        e = r.lex.entities[value.mention.keys[0]]
        v = next(iter(e.facts))
        return Step(var=v, value=e.facts[v])
    word = r.toks[value.start] if value.end - value.start == 1 else ""
    truth = TRUTH.get(word, _said_value(r.lex, key, word))
    return Step(var=key, options=opts, value=truth) if truth is not None else None


LOCATOR = re.compile(r"\b(by|near|beside|next to|behind|at|close to|nearest)\s*(the|a|that)?\s*$")


def _entity_moves(r: _Reading, us: list[Unit]) -> Step | None:
    """ "the forklift moves away": that entity is gone. Not when the entity only says where
    someone is ("the worker by the forklift steps back": the worker moves)."""
    if LOCATOR.search(r.text(us[0].start - 3, us[0].start)):
        return None
    facts = r.lex.entities[us[0].mention.keys[0]].facts
    return Step(clear=dict(facts)) if r.clearable(facts) else None


def _it_moves(r: _Reading, us: list[Unit]) -> Step:
    return Step(clear={})                     # "it moves away": the entity under discussion


def _action(r: _Reading, us: list[Unit]) -> Step:
    """ "step back 2 m", "half a metre closer", "guide you"."""
    act = next(u for u in us if u.code in "MA").mention.keys[0]
    n = next((u.quantity for u in us if u.code == "N"), None)
    return Step(action=act, amount=n.value if n is not None else None)


def _distance(r: _Reading, us: list[Unit]) -> Step | None:
    """ "if I were 3 m away": the distance between the points a move action moves."""
    movable = any(a.move is not None for a in r.lex.actions.values())
    return Step(var="distance", value=us[0].quantity.value) if movable and us[0].quantity.unit == "m" else None


def _entity(r: _Reading, us: list[Unit]) -> Step | None:
    """ "the forklift leaves", "the outfeed curtain is clear" (gone); "someone is at the
    outfeed" (there); an actionable entity named alone is there."""
    u = us[0]
    e = r.lex.entities[u.mention.keys[0]]
    if any(s.clear for _, s in r.steps) or set(e.facts) & {s.var for _, s in r.steps}:
        return None
    if LOCATOR.search(r.text(u.start - 3, u.start)) and any(s.action for _, s in r.steps):
        return None                   # "the worker by the forklift steps back": where, not what
    near = r.text(u.start - 3, u.start) + " | " + r.text(u.end, u.end + 4)
    if CLEAR.search(near):
        return Step(clear=dict(e.facts))
    if PRESENT.search(near) or any(r.spec.variables[v].actionable for v in e.facts):
        return Step(facts=dict(e.facts))
    return None


def _negated(r: _Reading, us: list[Unit]) -> Step | None:
    """ "if I were not guiding you", "if I no longer guided you": a yes/no action undone."""
    act = r.lex.actions[us[-1].mention.keys[0]]
    flags = {v: x for v, x in act.set.items() if isinstance(x, bool)}
    if len(flags) > 1:                        # "not holding the enabling switch": the one it names
        said = set(r.toks[us[-1].start:us[-1].end])
        named = {v: x for v, x in flags.items()
                 if set(tokens(" ".join(getattr(r.lex.variables.get(v), "words", ()) or (v.split(".")[-1],)))) & said
                 - {"the", "a", "an"}}
        flags = named if len(named) == 1 else flags
    if len(flags) != 1:
        return None
    (var, value), = flags.items()
    return Step(var=var, value=not value)


def _assign_not(r: _Reading, us: list[Unit]) -> Step | None:
    """ "the door were not locked": the value its phrase says, negated."""
    var = us[0].mention
    key = var.keys[0]
    v = r.spec.variables.get(key)
    word = r.toks[us[-1].start] if us[-1].end - us[-1].start == 1 else ""
    truth = TRUTH.get(word, _said_value(r.lex, key, word))
    if v is None or v.type.kind != "bool" or truth is None:
        return None
    return Step(var=key, options=_options(r.lex, var, r.toks), value=not truth)


def _verb_value(r: _Reading, us: list[Unit]) -> Step | None:
    """ "if I opened the door": a bool set by a word of its lexicon phrases before it."""
    var = us[-1].mention
    key = var.keys[0]
    v = r.spec.variables.get(key)
    if v is None or v.type.kind != "bool":
        return None
    word = r.toks[us[0].start]
    truth = _said_value(r.lex, key, word) if word not in TRUTH else None
    if truth is None:
        truth = _said_value(r.lex, key, stem(word)) if stem(word) != word else None
    if truth is None:
        return None
    neg = any(u.code == "X" for u in r.units if u.end <= us[0].start and u.start >= us[0].start - 2)
    return Step(var=key, options=_options(r.lex, var, r.toks), value=(not truth) if neg else truth)


def _pronoun_gone(r: _Reading, us: list[Unit]) -> Step | None:
    """ "what if it leaves?": the entity under discussion is gone."""
    alone = not r.steps and not any(u.code == "E" for u in r.units)
    return Step(clear={}) if alone and CLEAR.search(r.text(us[0].start, len(r.toks))) else None


STEP_RULES = [
    (r"VW*XW*(?=.)(.)", _assign_not),
    (r"VW*(?=.)(.)", _assign),
    (r"o(?:o(?=V))?V", _verb_value),
    (r"Eo{0,2}M", _entity_moves),
    (r"Po?M", _it_moves),
    (r"Xo{0,2}A", _negated),
    (r"Mo{0,3}N|No{0,3}M|M|A", _action),
    (r"N(?=F)", _distance),
    (r"E", _entity),
    (r"P", _pronoun_gone),
]


def steps_of(lex: Lexicon, toks: list[str], mentions: list[Mention], qty: list[Quantity]) -> list[Step]:
    """The hypothetical changes named, in the order they were said."""
    r = _Reading(lex, toks, mentions, qty)
    code = [u.code for u in r.units]
    for pattern, rule in STEP_RULES:
        for m in re.finditer(pattern, "".join(code)):
            span = range(m.start(), m.end())
            step = rule(r, [r.units[i] for i in span])
            if step is not None:
                r.steps.append((m.start(), step))
                for i in span:
                    code[i] = "#"
    return [s for _, s in sorted(r.steps, key=lambda x: x[0])]


def _units(lex: Lexicon, toks: list[str], mentions: list[Mention], qty: list[Quantity]) -> list[Unit]:
    """Mentions first; numbers where no mention is; every other token as a coded word."""
    at = {m.start: m for m in mentions}
    covered = {i for m in mentions for i in range(m.start, m.end)}
    nums = {q.start: q for q in qty if not covered & set(range(q.start, q.end))}
    out, i = [], 0
    while i < len(toks):
        if i in at:
            m = at[i]
            code = {"variable": "V", "entity": "E", "behaviour": "B"}.get(m.kind) or \
                ("M" if lex.actions[m.keys[0]].move is not None else "A")
            if code == "E" and "=" in m.keys[0] and m.end - m.start == 1 and toks[i] in ASSIGN_WORDS and \
                    toks[i - 1:i] not in (["my"], ["your"], ["the"], ["on"], ["at"], ["from"], ["is"], ["are"]):
                code = "W"            # "visibility goes back to 0.9": not the side called back
            out.append(Unit(code, m.start, m.end, mention=m))
            i = m.end
        elif i in nums:
            q = nums[i]
            out.append(Unit("N", q.start, q.end, quantity=q))
            i = q.end
        else:
            t = toks[i]
            away = t == "away" or (t == "from" and toks[i + 1:i + 2] in (["you"], ["the"]))
            neg = t in ("not", "never") or (t == "no" and toks[i + 1:i + 2] == ["longer"]) or \
                (t == "longer" and toks[i - 1:i] == ["no"])
            code = "X" if neg else "W" if t in ASSIGN_WORDS else "T" if t in TRUTH else "P" if t in PRONOUNS else \
                "F" if away else "o"
            out.append(Unit(code, i, i + 1))
            i += 1
    return out


def _enum_value(spec, var: str, words: list[str]) -> str | None:
    """The value of enum `var` that `words` start with ("zone c ..." for zone_c), longest first."""
    v = spec.variables.get(var)
    if v is None or v.type.kind != "enum":
        return None
    return next((x for x in sorted(v.type.values, key=len, reverse=True)
                 if words[:len(x.split("_"))] == x.split("_")), None)


def _said_value(lex: Lexicon, var: str, word: str) -> bool | None:
    """A bool's value from a word of its lexicon phrases ("open" in "the cell door is open")."""
    w = lex.variables.get(var)
    hits = [value for value, phrase in ((True, w and w.true), (False, w and w.false)) if phrase
            and word in _value_words(phrase)]
    return hits[0] if len(hits) == 1 else None


def _value_words(phrase: str) -> set[str]:
    """ "the cell door is closed and locked" -> {closed, locked}: the words after is / are."""
    words = tokens(phrase)
    at = next((i for i, w in enumerate(words) if w in ("is", "are", "am")), None)
    return set() if at is None else set(words[at + 1:]) - {"and", "or", "not", "the", "a", "an", "in", "its"}


_QUAL_BEFORE = {"minimum", "min", "maximum", "max", "required", "allowed", "permitted", "safety",
                "certified", "needed", "lowest", "highest", "smallest", "largest"}
_QUAL_AFTER = {"threshold", "thresholds", "limit", "limits", "minimum", "maximum", "requirement",
               "parameter", "bound", "setting"}


def qualified(lex: Lexicon, m: Mention, toks) -> tuple[str, ...]:
    """The certified parameters meant when a variable is named as a limit ("the minimum
    separation", "the visibility threshold"): the parameters of the constraints about that
    variable, narrowed to those whose doc shares the most words with the phrase."""
    before = toks[m.start - 1] if m.start > 0 else None
    after = toks[m.end] if m.end < len(toks) else None
    qual = [w for w, ok in ((before, before in _QUAL_BEFORE), (after, after in _QUAL_AFTER)) if ok]
    if not qual:
        return ()
    spec = lex.env.spec
    key = m.keys[0]
    cands = list(dict.fromkeys(p for c in spec.constraints.values() if key in c.variables or key in c.about
                               for p in sorted(c.parameters)))
    if not cands:
        return ()
    said = {stem(w) for w in qual + toks[m.start:m.end]} | {"minimum" if w == "min" else "maximum" if w == "max"
                                                           else w for w in qual}
    score = {p: len(said & set(stems(f"{p.replace('_', ' ')} {spec.parameters[p].doc}"))) for p in cands}
    best = max(score.values())
    return tuple(p for p in cands if score[p] == best) if best else tuple(cands)



def _options(lex: Lexicon, m: Mention, toks) -> tuple[str, ...]:
    """Every variable a generic short name could mean ("x": human.x, robot.x), narrowed by
    pronouns: "my"/"i" mean the listener's readings, "your"/"you" the speaker's."""
    key = m.keys[0]
    short = key.split(".")[-1]
    opts = [v for v in lex.env.spec.variables if v.split(".")[-1] == short] if "." in key else [key]
    if len(opts) > 1 and " ".join(toks[m.start:m.end]) == key:
        return (key,)                               # spelled out in full
    if len(opts) > 1:
        before = toks[max(0, m.start - 2):m.start]
        for pron, owner in (("my", "you"), ("i", "you"), ("your", "me"), ("you", "me")):
            if pron in before:
                mine = [v for v in opts if lex.owner(v) == owner]
                if mine:
                    return tuple(mine)
    return tuple(opts)
