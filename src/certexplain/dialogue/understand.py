"""A deterministic question parser: intent and arguments, from the envelope's lexicon.

Intents: why, why_not, what_if, clarify, command, status, unknown. The utterance is
tokenised and stemmed, lexicon phrases are matched longest first (behaviours,
entities, variables, actions), and the intent is read from cue patterns over the
remaining words. No network model, nothing evaluated."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from .lexicon import Lexicon
from .words import Quantity, normalise, quantities, stem, stems, tokens

INTENTS = ("why", "why_not", "what_if", "clarify", "command", "status", "unknown")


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


@dataclass
class Query:
    text: str
    intent: str
    behaviours: list[tuple[str, ...]] = field(default_factory=list)
    entities: list[str] = field(default_factory=list)
    variables: list[str] = field(default_factory=list)
    steps: list[Step] = field(default_factory=list)
    amount: Quantity | None = None    # a bare number ("what about 2 m?")
    more: bool = False                # compose with the hypothetical under discussion
    go_ahead: bool = False            # "do it", "let's go"
    deeper: bool = False              # a bare "why?" / "how so?"
    at: float | None = None           # a time named in the question ("at 12 s", "t = 12")
    parameters: list[str] = field(default_factory=list)   # certified parameters named (P ids)

    def behaviour(self, prefer: str | None = None, conservative: bool = False) -> str | None:
        """The behaviour meant: the first mention; an ambiguous one is resolved by `prefer`."""
        if not self.behaviours:
            return None
        opts = self.behaviours[0]
        if prefer in opts:
            return prefer
        return opts[-1] if conservative else opts[0]


_GO = {"do", "it", "that", "so", "go", "ahead", "let", "us", "for", "make", "proceed", "engage",
       "yes", "please", "ok", "okay", "sure", "alright", "now", "then", "right", "deal", "sounds",
       "good", "great", "fine", "start", "then", "!", "?", "."}
_GO_KEYS = re.compile(r"\b(do it|do that|do so|go ahead|let us go|let us do|go for it|make it so|"
                      r"proceed|engage|yes|ok|okay|sure|please do|alright|sounds good|deal|start)\b")
_WHAT_IF = re.compile(r"\bwhat if\b|\bwhat about\b|\bhow about\b|\bsuppos\w*\b|\bimagine\b|"
                      r"\bwhat (would|will) happen\b|\bwhat happens\b|^(and |but |so |ok |okay )*if\b|"
                      r"\bin case\b|\blet us say\b|\bsay i\b|\b(i|we) (could|can|will|would|shall|"
                      r"am going to|might) (\w+ )?ACT\b|\blet me (\w+ )?ACT\b|\bshould i (\w+ )?ACT\b|"
                      r"\b(i|we) (could|can|will|would|might) (go|stand|walk|move|be)\b|"
                      r"\bwould (it|that|you)\b.*\bif\b|\b(could|can|would) you\b.*\bif\b|\bif (i|you|we|the|it|my|your)\b")
_WHY_NOT = re.compile(r"\bwhy\b( \w+){0,3} not\b|\bhow come\b( \w+){0,3} not\b|"
                      r"\bwhat (is |are )?(BEH|(stop|prevent|keep|block|hold)\w*) (you|it) from\b|\bwhy no\b|"
                      r"^(and |so |but )?(can|could|will|would|may) (you|it|not you|you not) (please |still |now )?(not )?BEH\b|"
                      r"\bare you (able|allowed|permitted) to\b|"
                      r"\b(is|are) (it |BEH |BEH mode )?(possible|allowed|permitted|ok|okay|safe)\b|"
                      r"\bwhy (is|are) (not )?BEH (mode )?(not )?(possible|allowed|permitted)\b|"
                      r"^(so |and |but )?why not\b|\bwhy( \w+){0,2} (still|only) BEH\b|\bwhy( \w+){0,2} instead\b|"
                      r"\bwhat would it take\b|\bwhat do (i|you) need\b|\bhow (can|could|do) (i|we) (get|make) you\b")
_CLARIFY = re.compile(r"^(and |so |but |oh |ok |okay )*(was|is|were|did|does|do|are|has|had|could) "
                      r"(it|that|this|there|the|a|ENT)\b|\bbecause of\b|\bdue to\b|\bcaused by\b|"
                      r"\bdo you mean\b|\byou mean\b|\bwhich (one|constraint|threshold|rule|limit|zone)\b|"
                      r"\bwhat (threshold|limit|rule|constraint|zone)\b|\bwhat do you mean\b|^(the )?ENT\b")
_WHY = re.compile(r"\bwhy\b|\bwhat BEH (you|it)\b|\bhow come\b|\bwhat (made|make|caus|trigger|is the reason|was the reason|"
                  r"happened|went wrong|is wrong|is the problem|is up)\w*|\breasons?\b|\bexplain\w*\b|"
                  r"\bhow so\b|\bbecause of what\b|\bwhat for\b|\bhuh\b|\bcause\b|\bmore detail\w*\b|"
                  r"\btell me more\b|\bgo on\b|\bdetails?\b|\bwhat exactly\b|\belaborate\b|\band then\b")
_STATUS = re.compile(r"\bwhat are you doing\b|\bstatus\b|\bwhat is (your|the) (state|status|mode|situation|"
                     r"decision|behaviour|behavior)\b|\bwhat mode\b|\bwhere are you\b|\bwhere am i\b|"
                     r"\bare you (moving|ok|okay|running|working|busy|active|still)\b|"
                     r"\bhow are (you|things)\b|\bwhat is (happening|going on|BEH)( \?)?$|\breport\b|\bhow far\b|"
                     r"\bhow fast\b|\bwhat is (your|the|my) VAR\b|\bcurrent\w*\b|\bright now\b|\bsituation\b|"
                     r"\bwhat are you up to\b|\bare you BEH\b|\bwhat (is|was) (your|the) (decision|behaviour|behavior)\b|"
                     r"\bhow is (it|everything) going\b|\bwhat now\b|\bVAR (am i|are you|are we|is it)\b|"
                     r"^(and |so |but )?(is|are) (the |my |your )?VAR\b|^(and |so )?VAR \?$|\bhow (many|much) VAR\b")
_HOW = re.compile(r"\bhow (far|close|near|fast|quick|quickly|slow|slowly|heavy|high|low|long)\b")
_COMMAND = re.compile(r"^(please |now |ok |okay |then |right |alright |so |and )*(BEH)\b|"
                      r"\b(switch|change|go|get|put yourself|move) (back )?(in)?to BEH\b|\bstart BEH\b|"
                      r"\benter BEH\b|\bBEH (now|please|mode|then)\b|\bi want you to BEH\b|\bplease BEH\b|"
                      r"\b(you can|you may|you should|go and) BEH\b|\bgo back to BEH\b|\bresume BEH\b|"
                      r"\bBEH !")
_MORE = re.compile(r"\b(more|further|another|again|also|extra|additional|too|as well)\b|^(and|plus) ")
_CLEAR = re.compile(r"\b(leav\w*|left|gone|go away|goes away|drive\w* (off|away)|clear\w*|no longer|"
                    r"not there|was not there|were not there|without|mov\w* away|mov\w* off|no)\b")
_PRONOUNS = {"it", "that", "they", "this"}
_T = r"(-?(?:\d+(?:\.\d*)?|\.\d+)(?:e[+-]?\d+)?)"
_AT = re.compile(r"\b(?:at|around|about) (?:t ?= ?)?" + _T + r" ?(?:s|sec|secs|seconds)\b|\b(?:(?:at|around|about) )?t ?= ?" + _T + r"(?![\w.])")
_ASSIGN_WORDS = {"=", "is", "was", "were", "to", "at", "of", "becomes", "became", "equals", "be",
                 "went", "goes", "gets", "got", "dropped", "drops", "rose", "rises", "fell", "falls",
                 "back", "up", "down", "only", "just", "set", "reaches", "reached", "had", "has",
                 "only", "around", "about", "exactly", "been"}


def _match(lex: Lexicon, stems: list[str]) -> list[Mention]:
    """Longest-first, non-overlapping lexicon matches over the stems."""
    out: list[Mention] = []
    i, n = 0, len(stems)
    by_first = lex.by_first
    while i < n:
        best = None
        for p in by_first.get(stems[i], ()):
            k = len(p.stems)
            if tuple(stems[i:i + k]) == p.stems:
                if best is None or k > len(best[0].stems) or (k == len(best[0].stems) and best[0].generic and not p.generic):
                    best = [p]
                elif k == len(best[0].stems) and p.kind == best[0].kind and p.generic == best[0].generic \
                        and p.key not in [q.key for q in best]:
                    best.append(p)
        if best is None:
            i += 1
            continue
        k = len(best[0].stems)
        out.append(Mention(best[0].kind, tuple(p.key for p in best), i, i + k))
        i += k
    return out


def _coded(toks: list[str], mentions: list[Mention], qty: list[Quantity]) -> str:
    """The utterance with matched spans replaced by BEH/ENT/VAR/ACT/NUM, for the cue patterns."""
    code = list(toks)
    spans = [(m.start, m.end, {"behaviour": "BEH", "entity": "ENT", "variable": "VAR", "action": "ACT"}[m.kind])
             for m in mentions] + [(q.start, q.end, "NUM") for q in qty]
    for s, e, c in sorted(spans, reverse=True):
        if all(code[j] is not None for j in range(s, e)):
            code[s:e] = [c] + [None] * (e - s - 1)
    return " ".join(t for t in code if t is not None)


@dataclass
class _Utterance:
    toks: list[str]
    plain: str
    coded: str
    words: list[str]
    mentions: list[Mention]
    qty: list[Quantity]


def _about(q: Query, u: _Utterance) -> bool:
    return bool(re.search(r"\bwhat about\b|\bhow about\b", u.plain))


def _what_if(q: Query, u: _Utterance) -> str | None:
    if not _WHAT_IF.search(u.coded):
        return None
    if not q.steps:
        bare = [x for x in u.qty if not any(m.start <= x.start < m.end for m in u.mentions)]
        if bare:
            q.amount = bare[0]
        elif q.entities and _about(q, u):
            return "clarify"
        elif q.behaviours and _about(q, u):
            return "why_not"
    return "what_if"


def _why(q: Query, u: _Utterance) -> str | None:
    if not _WHY.search(u.coded):
        return None
    q.deeper = len(u.words) <= 3 and not q.behaviours and not q.entities
    return "why"


# Intent rules, first match wins: (intent, test) or a function that returns the intent.
_RULES = [
    _what_if,
    ("why_not", lambda q, u: _WHY_NOT.search(u.coded)),
    ("clarify", lambda q, u: q.entities and _CLARIFY.search(u.coded)),
    _why,
    ("clarify", lambda q, u: _CLARIFY.search(u.coded) and re.search(r"\b(which|what|mean)\b", u.plain)),
    ("status", lambda q, u: _STATUS.search(u.coded) or _HOW.search(u.plain)),
    ("command", lambda q, u: q.behaviours and _COMMAND.search(u.coded)),
    ("what_if", lambda q, u: q.steps and ("?" in u.toks or re.search(r"\bif\b", u.plain))),
    ("clarify", lambda q, u: q.entities),
]


def understand(text: str, lex: Lexicon) -> Query:
    """Classify one utterance and extract its arguments."""
    norm = normalise(text)
    at = _AT.search(norm)
    toks = tokens(_AT.sub(" ", norm) if at else text)
    qty = quantities(toks)
    mentions = [m for m in _match(lex, [stem(t) for t in toks])
                if not any(q.start <= m.start and m.end <= q.end for q in qty)]
    plain = " ".join(toks)
    u = _Utterance(toks, plain, _coded(toks, mentions, qty), [t for t in toks if t not in "!?."], mentions, qty)
    q = Query(text=text, intent="unknown")
    q.behaviours = [m.keys for m in mentions if m.kind == "behaviour"]
    q.entities = [k for m in mentions if m.kind == "entity" for k in m.keys[:1]]
    q.variables = [m.keys[0] for m in mentions if m.kind == "variable"]
    q.more = bool(_MORE.search(plain))
    q.parameters = _parameters(lex, norm, toks, mentions)
    if at:
        q.at = float(at.group(1) or at.group(2))
    if u.words and set(u.words) <= _GO and _GO_KEYS.search(plain):
        q.intent, q.go_ahead = "command", True
        return q
    q.steps = _steps(lex, toks, mentions, qty)
    for rule in _RULES:
        intent = rule(q, u) if callable(rule) else (rule[0] if rule[1](q, u) else None)
        if intent:
            q.intent = intent
            break
    return q


# Hypothetical steps --------------------------------------------------------------------
_TRUE_WORDS = {"true", "yes", "on"}
_FALSE_WORDS = {"false", "no", "off"}
_PRESENT = re.compile(r"\b(is|are|was|were|be|there|present|back|here|comes?|came|enters?|entered|"
                      r"arrives?|arrived|returns?|returned|shows? up|appears?|appeared)\b")


def _state_words(phrase: str | None) -> set[str]:
    """The words that say a bool's value in its lexicon phrase: "the cell door is closed and
    locked" -> {closed, locked} (those after is/are)."""
    if not phrase:
        return set()
    words = tokens(phrase)
    at = next((i for i, w in enumerate(words) if w in ("is", "are", "am")), None)
    return {w for w in words[at + 1:] if w not in ("and", "or", "not", "the", "a", "an", "in", "its")} \
        if at is not None else set()


class _Steps:
    """The hypothetical changes named in one utterance, read pass by pass (see PASSES)."""

    def __init__(self, lex: Lexicon, toks: list[str], mentions: list[Mention], qty: list[Quantity]):
        self.lex, self.spec, self.toks, self.qty = lex, lex.env.spec, toks, qty
        self.ordered = sorted(mentions, key=lambda m: m.start)
        self.used: set[int] = set()               # quantities consumed
        self.taken: set[int] = set()              # entity mentions consumed (by position)
        self.steps: list[Step] = []

    def number_at(self, j: int) -> int | None:
        return next((i for i, x in enumerate(self.qty) if x.start == j and i not in self.used), None)

    def number_near(self, m: Mention, limit: int = 3) -> int | None:
        after = [i for i, x in enumerate(self.qty) if i not in self.used and m.end <= x.start <= m.end + limit]
        before = [i for i, x in enumerate(self.qty) if i not in self.used and m.start - limit <= x.end <= m.start]
        return after[0] if after else (before[-1] if before else None)

    def at(self, j: int, kind: str) -> Mention | None:
        return next((x for x in self.ordered if x.start == j and x.kind == kind), None)

    def clearable(self, facts: dict) -> bool:
        return all("none" in self.spec.variables[v].type.values for v in facts
                   if self.spec.variables[v].type.kind == "enum")

    # passes ------------------------------------------------------------------------
    def assignment(self, m: Mention) -> None:
        """ "x = 8", "visibility were 0.7", "the zone is zone c", "guiding is true"."""
        j = m.end
        while j < len(self.toks) and self.toks[j] in _ASSIGN_WORDS:
            j += 1
        qi, ent = self.number_at(j), self.at(j, "entity")
        key = m.keys[0]
        value = self.enum_value(key, j)
        if value is not None:                       # "the key is at teach": a value of that enum
            self.taken.add(j)
            self.steps.append(Step(var=key, options=_options(self.lex, m, self.toks), value=value))
        elif qi is not None:
            self.used.add(qi)
            x = self.qty[qi]
            self.steps.append(Step(var=key, options=_options(self.lex, m, self.toks), value=x.value,
                                   unit=x.unit, params=_qualified(self.lex, m, self.toks)))
        elif ent is not None:
            self.taken.add(ent.start)
            e = self.lex.entities[ent.keys[0]]
            var = next(iter(e.facts))
            self.steps.append(Step(var=var, value=e.facts[var]))
        elif j < len(self.toks):
            value = self.bool_word(key, self.toks[j])
            if value is not None:
                self.steps.append(Step(var=key, options=_options(self.lex, m, self.toks), value=value))

    def enum_value(self, var: str, j: int) -> str | None:
        """The value of enum `var` spelled at token j ("zone c" for zone_c), longest first."""
        v = self.spec.variables.get(var)
        if v is None or v.type.kind != "enum":
            return None
        for value in sorted(v.type.values, key=lambda x: -len(x)):
            words = value.split("_")
            if self.toks[j:j + len(words)] == words:
                return value
        return None

    def bool_word(self, var: str, word: str) -> bool | None:
        if word in _TRUE_WORDS or word in _FALSE_WORDS:
            return word in _TRUE_WORDS
        w = self.lex.variables.get(var)
        said = {value: _state_words(phrase) for value, phrase in ((True, w.true), (False, w.false))} if w else {}
        hits = [value for value, words in said.items() if word in words]
        return hits[0] if len(hits) == 1 else None

    def action(self, m: Mention) -> None:
        """ "step back 2 m", "guide you", "the forklift moves away", "it moves off"."""
        a = self.lex.actions[m.keys[0]]
        if a.move is not None:
            subject = next((x for x in self.ordered if x.kind == "entity" and 0 <= m.start - x.end <= 2), None)
            if subject is not None and self.clearable(self.lex.entities[subject.keys[0]].facts):
                self.taken.add(subject.start)
                self.steps.append(Step(clear=dict(self.lex.entities[subject.keys[0]].facts)))
                return
            if set(self.toks[max(0, m.start - 2):m.start]) & _PRONOUNS:
                self.steps.append(Step(clear={}))   # "it moves away": the entity under discussion
                return
        amount = None
        if a.move is not None:
            qi = self.number_near(m)
            if qi is not None:
                self.used.add(qi)
                amount = self.qty[qi].value
        self.steps.append(Step(action=a.id, amount=amount))

    def distance(self) -> None:
        """ "if I were 3 m away": the distance between the points an action moves."""
        if not any(a.move is not None for a in self.lex.actions.values()):
            return
        for i, x in enumerate(self.qty):
            after = self.toks[x.end:x.end + 2]
            if i not in self.used and x.unit == "m" and (
                    after[:1] == ["away"] or after[:2] in (["from", "you"], ["from", "the"])):
                self.used.add(i)
                self.steps.append(Step(var="distance", value=x.value))

    def pronoun_gone(self) -> None:
        if not self.steps and not any(m.kind == "entity" for m in self.ordered) \
                and _CLEAR.search(" ".join(self.toks)) and set(self.toks) & _PRONOUNS:
            self.steps.append(Step(clear={}))   # "what if it leaves?"

    def entity(self, m: Mention) -> None:
        """ "the forklift leaves" / "the outfeed curtain is clear" (gone); "someone is at the
        outfeed" (there); an actionable entity named alone is there."""
        if m.start in self.taken or any(s.clear for s in self.steps):
            return
        e = self.lex.entities[m.keys[0]]
        if any(v in {s.var for s in self.steps if s.var} for v in e.facts):
            return
        near = self.toks[max(0, m.start - 3):m.start] + ["|"] + self.toks[m.end:m.end + 4]
        if _CLEAR.search(" ".join(near)):
            self.steps.append(Step(clear=dict(e.facts)))
        elif _PRESENT.search(" ".join(near)) or any(self.spec.variables[v].actionable for v in e.facts):
            self.steps.append(Step(facts=dict(e.facts)))


PASSES = [("variable", _Steps.assignment), ("action", _Steps.action), (None, _Steps.distance),
          (None, _Steps.pronoun_gone), ("entity", _Steps.entity)]


def _steps(lex: Lexicon, toks, mentions: list[Mention], qty: list[Quantity]) -> list[Step]:
    """The hypothetical changes named: assignments, actions with amounts, distances, entities
    gone or there - one pass each, in PASSES order (earlier passes consume what they read)."""
    r = _Steps(lex, toks, mentions, qty)
    for kind, fn in PASSES:
        if kind is None:
            fn(r)
        else:
            for m in [x for x in r.ordered if x.kind == kind]:
                fn(r, m)
    return r.steps


_QUAL_BEFORE = {"minimum", "min", "maximum", "max", "required", "allowed", "permitted", "safety",
                "certified", "needed", "lowest", "highest", "smallest", "largest"}
_QUAL_AFTER = {"threshold", "thresholds", "limit", "limits", "minimum", "maximum", "requirement",
               "parameter", "bound", "setting"}


def _qualified(lex: Lexicon, m: Mention, toks) -> tuple[str, ...]:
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
    cands = [p for c in spec.constraints.values() if key in c.variables or key in c.about
             for p in sorted(c.parameters)]
    cands = list(dict.fromkeys(cands))
    if not cands:
        return ()
    said = {stem(w) for w in qual + toks[m.start:m.end]} | {"minimum" if w == "min" else "maximum" if w == "max"
                                                           else w for w in qual}
    score = {p: len(said & set(stems(f"{p.replace('_', ' ')} {spec.parameters[p].doc}"))) for p in cands}
    best = max(score.values())
    return tuple(p for p in cands if score[p] == best) if best else tuple(cands)


def _parameters(lex: Lexicon, text: str, toks, mentions: list[Mention]) -> list[str]:
    """Certified parameters named in the utterance: by id ("d_min", "P.d_min") or as a
    qualified variable ("the minimum separation")."""
    spec = lex.env.spec
    out = [w for pre, w in re.findall(r"(?<![\w.])(p\.)?([a-z_][a-z0-9_]*)\b", text)
           if w in spec.parameters and (pre or "_" in w)]
    for m in mentions:
        if m.kind == "variable":
            out += _qualified(lex, m, toks)
    return list(dict.fromkeys(out))


def _options(lex: Lexicon, m: Mention, toks) -> tuple[str, ...]:
    """Every variable a generic short name could mean ("x": human.x, robot.x), narrowed by
    pronouns: "my"/"i" mean the human, "your"/"you" the robot."""
    key = m.keys[0]
    short = key.split(".")[-1]
    opts = [v for v in lex.env.spec.variables if v.split(".")[-1] == short] if "." in key else [key]
    if len(opts) > 1 and " ".join(toks[m.start:m.end]) == key:
        return (key,)                               # spelled out in full
    if len(opts) > 1:
        before = toks[max(0, m.start - 2):m.start]
        for pron, group in (("my", "human"), ("i", "human"), ("your", "robot"), ("you", "robot")):
            if pron in before:
                g = [v for v in opts if v.startswith(group + ".")]
                if g:
                    return tuple(g)
    return tuple(opts)
