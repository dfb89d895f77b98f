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
    clear: dict | None = None         # entity facts to clear ("the forklift leaves")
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
                     r"\bhow is (it|everything) going\b|\bwhat now\b")
_COMMAND = re.compile(r"^(please |now |ok |okay |then |right |alright |so |and )*(BEH)\b|"
                      r"\b(switch|change|go|get|put yourself|move) (back )?(in)?to BEH\b|\bstart BEH\b|"
                      r"\benter BEH\b|\bBEH (now|please|mode|then)\b|\bi want you to BEH\b|\bplease BEH\b|"
                      r"\b(you can|you may|you should|go and) BEH\b|\bgo back to BEH\b|\bresume BEH\b|"
                      r"\bBEH !")
_MORE = re.compile(r"\b(more|further|another|again|also|extra|additional|too|as well)\b|^(and|plus) ")
_CLEAR = re.compile(r"\b(leav\w*|left|gone|go away|goes away|drive\w* (off|away)|clear\w*|no longer|"
                    r"not there|was not there|were not there|without|mov\w* away|mov\w* off|no)\b")
_PRONOUNS = {"it", "that", "they", "this"}
_AT = re.compile(r"\b(?:at|around|about) (?:t ?= ?)?(-?\d+(?:\.\d+)?) ?(?:s|sec|secs|seconds)\b|\b(?:(?:at|around|about) )?t ?= ?(-?\d+(?:\.\d+)?)\b")
_ASSIGN_WORDS = {"=", "is", "was", "were", "to", "at", "of", "becomes", "became", "equals", "be",
                 "went", "goes", "gets", "got", "dropped", "drops", "rose", "rises", "fell", "falls",
                 "back", "up", "down", "only", "just", "set", "reaches", "reached", "had", "has",
                 "only", "around", "about", "exactly", "been"}


def _match(lex: Lexicon, stems: list[str]) -> list[Mention]:
    """Longest-first, non-overlapping lexicon matches over the stems."""
    out: list[Mention] = []
    i, n = 0, len(stems)
    by_first: dict[str, list] = {}
    for p in lex.phrases:
        by_first.setdefault(p.stems[0], []).append(p)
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


def understand(text: str, lex: Lexicon) -> Query:
    """Classify one utterance and extract its arguments."""
    at = _AT.search(normalise(text))
    toks = tokens(_AT.sub(" ", normalise(text)) if at else text)
    st = [stem(t) for t in toks]
    qty = quantities(toks)
    mentions = [m for m in _match(lex, st)
                if not any(q.start <= m.start and m.end <= q.end for q in qty)]
    coded = _coded(toks, mentions, qty)
    plain = " ".join(toks)
    q = Query(text=text, intent="unknown")
    q.behaviours = [m.keys for m in mentions if m.kind == "behaviour"]
    q.entities = [k for m in mentions if m.kind == "entity" for k in m.keys[:1]]
    q.variables = [m.keys[0] for m in mentions if m.kind == "variable"]
    q.more = bool(_MORE.search(plain))
    q.parameters = _parameters(lex, normalise(text), toks, mentions)
    if at:
        q.at = float(at.group(1) or at.group(2))

    words = [t for t in toks if t not in "!?."]
    if words and set(words) <= _GO and _GO_KEYS.search(plain):
        q.intent, q.go_ahead = "command", True
        return q

    steps = _steps(lex, toks, mentions, qty, plain)
    q.steps = steps
    if _WHAT_IF.search(coded):
        q.intent = "what_if"
        if not steps:
            bare = [x for x in qty if not any(m.start <= x.start < m.end for m in mentions)]
            if bare:
                q.amount = bare[0]
            elif q.entities and re.search(r"\bwhat about\b|\bhow about\b", plain):
                q.intent = "clarify"
            elif q.behaviours and re.search(r"\bwhat about\b|\bhow about\b", plain):
                q.intent = "why_not"
        return q
    if _WHY_NOT.search(coded):
        q.intent = "why_not"
        return q
    if q.entities and _CLARIFY.search(coded):
        q.intent = "clarify"
        return q
    if _WHY.search(coded):
        q.intent = "why"
        q.deeper = len(words) <= 3 and not q.behaviours and not q.entities
        return q
    if _CLARIFY.search(coded) and re.search(r"\b(which|what|mean)\b", plain):
        q.intent = "clarify"
        return q
    if _STATUS.search(coded):
        q.intent = "status"
        return q
    if q.behaviours and _COMMAND.search(coded):
        q.intent = "command"
        return q
    if steps and ("?" in toks or re.search(r"\bif\b", plain)):
        q.intent = "what_if"
        return q
    if q.entities:
        q.intent = "clarify"
    return q


def _steps(lex: Lexicon, toks, mentions: list[Mention], qty: list[Quantity], plain: str) -> list[Step]:
    """The hypothetical changes named: actions with amounts, assignments, entities cleared."""
    used: set[int] = set()
    steps: list[Step] = []
    spec = lex.env.spec

    def number_after(end: int, limit: int = 3):
        for i, x in enumerate(qty):
            if i not in used and end <= x.start <= end + limit:
                return i
        return None

    def number_before(start: int, limit: int = 3):
        for i, x in reversed(list(enumerate(qty))):
            if i not in used and start - limit <= x.end <= start:
                return i
        return None

    ordered = sorted(mentions, key=lambda m: m.start)
    for k, m in enumerate(ordered):
        if m.kind != "variable":
            continue
        j = m.end
        while j < len(toks) and toks[j] in _ASSIGN_WORDS:
            j += 1
        nxt = next((x for x in ordered if x.start == j), None)
        qi = next((i for i, x in enumerate(qty) if x.start == j and i not in used), None)
        if qi is not None:
            used.add(qi)
            steps.append(Step(var=m.keys[0], options=_options(lex, m, toks), value=qty[qi].value,
                              unit=qty[qi].unit, params=_qualified(lex, m, toks)))
        elif nxt is not None and nxt.kind == "entity":
            e = lex.entities[nxt.keys[0]]
            var = next(iter(e.facts))
            steps.append(Step(var=var, value=e.facts[var]))
        elif j < len(toks) and toks[j] in ("true", "false", "yes", "no", "on", "off"):
            steps.append(Step(var=m.keys[0], options=_options(lex, m, toks),
                              value=toks[j] in ("true", "yes", "on")))

    for m in ordered:
        if m.kind != "action":
            continue
        a = lex.actions[m.keys[0]]
        subject = next((x for x in ordered if x.kind == "entity" and 0 <= m.start - x.end <= 2), None)
        if subject is not None and a.move is not None:
            e = lex.entities[subject.keys[0]]
            if all("none" in spec.variables[v].type.values for v in e.facts
                   if spec.variables[v].type.kind == "enum"):
                steps.append(Step(clear=dict(e.facts)))
                continue
        if a.move is not None and set(toks[max(0, m.start - 2):m.start]) & _PRONOUNS:
            steps.append(Step(clear={}))             # "it moves away": the entity under discussion
            continue
        amount = None
        if a.move is not None:
            qi = number_after(m.end)
            if qi is None:
                qi = number_before(m.start)
            if qi is not None:
                used.add(qi)
                amount = qty[qi].value
        steps.append(Step(action=a.id, amount=amount))

    # "if I were 3 m away": the distance between the points an action moves
    for i, x in enumerate(qty):
        if i in used or x.unit != "m":
            continue
        after = toks[x.end:x.end + 2]
        if after[:1] == ["away"] or after[:2] in (["from", "you"], ["from", "the"]):
            mover = next((a for a in lex.actions.values() if a.move is not None), None)
            if mover is not None:
                used.add(i)
                steps.append(Step(var="distance", value=x.value))

    if not steps and not any(m.kind == "entity" for m in mentions) and _CLEAR.search(plain) \
            and set(toks) & _PRONOUNS:
        steps.append(Step(clear={}))                 # "what if it leaves?"
    assigned = {s.var for s in steps if s.var}
    for m in ordered:
        if m.kind != "entity" or any(s.clear for s in steps):
            continue
        e = lex.entities[m.keys[0]]
        if any(v in assigned for v in e.facts):
            continue
        around = " ".join(toks[max(0, m.start - 3):m.end + 4])
        if _CLEAR.search(around) and all("none" in spec.variables[v].type.values for v in e.facts
                                          if spec.variables[v].type.kind == "enum"):
            steps.append(Step(clear=dict(e.facts)))
        elif any(spec.variables[v].actionable for v in e.facts):
            steps.append(Step(var=next(iter(e.facts)), value=next(iter(e.facts.values()))))
    return steps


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
