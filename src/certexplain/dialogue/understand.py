"""A deterministic question parser: intent and arguments, from the envelope's lexicon.

Intents: why, why_not, what_if, clarify, command, status, unknown. The utterance is
tokenised and stemmed, lexicon phrases are matched longest first (behaviours,
entities, variables, actions), and the intent is read from cue patterns over the
remaining words. No network model, nothing evaluated."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from .lexicon import Lexicon
from .steps import Mention, Step, qualified, steps_of
from .words import Quantity, normalise, quantities, stem, tokens

INTENTS = ("why", "why_not", "what_if", "clarify", "command", "status", "when", "unknown", "who",
           "sure", "sharper")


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
                      r"^(and |so |but )?(can|could|will|would|may) (you|it|not you|you not) (please |still |now |just )*(not )?BEH\b|"
                      r"\bare you (able|allowed|permitted) to\b|"
                      r"\b(is|are) (it |BEH |BEH mode )?(possible|allowed|permitted|ok|okay|safe)\b|"
                      r"\b(would|will|could) (it|that) be (possible|allowed|ok|okay|safe|fine) to\b|"
                      r"\bshould (you|it) (be )?(moving|going|working|BEH)\b|"
                      r"\bwhy (is|are) (not )?BEH (mode )?(not )?(possible|allowed|permitted)\b|"
                      r"^(so |and |but )?why not\b|\bwhy( \w+){0,2} (still|only) BEH\b|\bwhy( \w+){0,2} instead\b|"
                      r"\bwhat would it take\b|\bwhat do (i|you) need\b|\bhow (can|could|do) (i|we) (get|make) you\b|"
                      r"\bwhat (can|could|should) (i|we) do\b|\bcan (i|we) (do anything|do something|help)\b|"
                      r"\bhow (can|could) (i|we) help\b|\bis there anything (i|we) can do\b")
_CLARIFY = re.compile(r"^(and |so |but |oh |ok |okay )*(was|is|were|did|does|do|are|has|had|could) "
                      r"(it|that|this|there|the|a|ENT)\b|\bbecause of\b|\bdue to\b|\bcaused by\b|"
                      r"\bdo you mean\b|\byou mean\b|\bwhich (one|constraint|threshold|rule|limit|zone)\b|"
                      r"\bwhat (threshold|limit|rule|constraint|zone)\b|\bwhat do you mean\b|^(the )?ENT\b")
_WHY = re.compile(r"\bwhy\b|\bwhat BEH (you|it)\b|\bhow come\b|\bwhat (made|make|caus|trigger|is the reason|was the reason|"
                  r"happened|went wrong|is wrong|is the problem|is up)\w*|\breasons?\b|\bexplain\w*\b|"
                  r"\bhow so\b|\bbecause of what\b|\bwhat for\b|\bhuh\b|\bcause\b|\bmore detail\w*\b|"
                  r"\btell me more\b|\bgo on\b|\bdetails?\b|\bwhat exactly\b|\belaborate\b|\band then\b|"
                  r"\bbind\w*\b|\bactive set\b|\bmargins?\b|\bsufficient\b|\bin numbers\b|\bminimal reason\b|\btripp?\w*\b|\btrigger\w*\b|\bfired\b|\bkicked in\b|\bwhich (constraint|rule|check)s? (is |are )?"
                  r"(violated|failing|failed|broken)\b")
_STATUS = re.compile(r"\bwhat are you doing\b|\bstatus\b|\bwhat is (your|the) (state|status|mode|situation|"
                     r"decision|behaviour|behavior)\b|\bwhat mode\b|\bwhere are you\b|\bwhere am i\b|"
                     r"\bare you (moving|ok|okay|running|working|busy|active|still)\b|"
                     r"\bhow are (you|things)\b|\bwhat (is|was) (happening|going on|BEH)( \?)?$|\bwhat (are )?you doing\b|\breport\b|\bhow far\b|"
                     r"\bhow fast\b|\bwhat is (your|the|my) VAR\b|\bcurrent\w*\b|\bright now\b|\bsituation\b|"
                     r"\bwhat are you up to\b|\bare you BEH\b|\bwhat (is|was) (your|the) (decision|behaviour|behavior)\b|"
                     r"\bhow is (it|everything) going\b|\bwhat now\b|\bVAR (am i|are you|are we|is it)\b|"
                     r"^(and |so |but )?(is|are) (the |my |your )?VAR\b|^(and |so |and what about |what about )?(the |my |your )?VAR( value| reading| level| now| setting)? \?$|\bhow (many|much) VAR\b")
_WHEN = re.compile(r"\bwhen (will|can|could|would|do|are|shall|might|may) (you|i|we|it)\b|"
                   r"\bhow (long|much longer|soon)\b( \w+){0,2} (until|till|before|will|must|do|are|have|can)\b|"
                   r"\bhow (much )?longer\b|\bhow soon\b|\bat what time\b|\bwhen (again|next)\b|"
                   r"\bwhen (are )?(you|it) (going to|gonna)\b")
_HOW = re.compile(r"\bhow (far|close|near|fast|quick|quickly|slow|slowly|heavy|high|low|long)\b")
_COMMAND = re.compile(r"^(please |now |ok |okay |then |right |alright |so |and )*(BEH)\b|"
                      r"\b(switch|change|go|get|put yourself|move) (back )?(in)?to BEH\b|\bstart BEH\b|"
                      r"\benter BEH\b|\bBEH (now|please|mode|then)\b|\bi want you to BEH\b|\bplease BEH\b|"
                      r"\b(you can|you may|you should|go and) BEH\b|\bgo back to BEH\b|\bresume BEH\b|"
                      r"\bBEH !")
_MORE = re.compile(r"\b(more|further|another|again|also|extra|additional|too|as well)\b|^(and|plus) ")
_T = r"(-?(?:\d+(?:\.\d*)?|\.\d+)(?:e[+-]?\d+)?)"
_AT = re.compile(r"\b(?:at|around|about) (?:t ?= ?)?" + _T + r" ?(?:s|sec|secs|seconds)\b|\b(?:(?:at|around|about) )?t ?= ?" + _T + r"(?![\w.])")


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


def _enough(q: Query, u: _Utterance) -> str | None:
    """ "is that enough?", "would that work?": the what-if under discussion, asked again."""
    if re.match(r"^(and |so |but |ok )*(is|would|will|does) (that|this|it) (be )?(enough|sufficient|work|help|"
                r"do it|do the trick|be enough|make a difference|change anything)\b", u.plain) and not q.steps:
        q.more = True
        return "what_if"
    return None


def _more(q: Query, u: _Utterance) -> str | None:
    """ "and one more metre?", "and 3 more?", "and another 0.3?", "and to 0.3?": a follow-up
    amount for the what-if under discussion."""
    if not re.match(r"^(and |plus |also |then |ok |so )*(to |by |another |one more|a further|\S+ more|more)", u.plain) \
            and not re.match(r"^(and |ok |so |no |make it )*(\S+ ){1,3}instead\b", u.plain):
        return None
    if q.behaviours or q.entities or len(u.words) > 6:
        return None
    if re.match(r"^(and |plus |also |then |ok |so )*(one more|another one|another|more|the same again)( \?)?$", u.plain):
        q.amount, q.more = Quantity(1.0, None, 0, 0), True
        return "what_if"
    bare = [x for x in u.qty if not any(m.start <= x.start < m.end for m in u.mentions)]
    if not bare or q.steps:
        return None
    q.amount = bare[0]
    q.more = bool(_MORE.search(u.plain)) and not re.search(r"\bto\b", u.plain)
    return "what_if"


# Intent rules, first match wins: (intent, test) or a function that returns the intent.
_RULES = [
    lambda q, u: _uncertainty_intent(q.text),
    _enough,
    _more,
    _what_if,
    ("who", lambda q, u: re.match(r"(who|which (one|member|person|people|worker|workers|human|humans))\b", u.plain)),
    ("when", lambda q, u: _WHEN.search(u.plain) or re.search(r"\bwhen (can|will|could|would|does|do|is|may) (the )?BEH\b", u.coded)),
    ("why_not", lambda q, u: _WHY_NOT.search(u.coded) or (q.behaviours and re.search(
        r"\b(blocking )?cores?\b|\bfixable\b|\bfixability\b|\bviolated for\b", u.plain))),
    ("status", lambda q, u: re.search(r"\b(candidate|digest|version|envelope id|which envelope|requested|request)\b",
                                      u.plain) and not q.steps),
    ("clarify", lambda q, u: q.parameters and not q.steps and not re.search(r"\bif\b", u.plain)),
    ("clarify", lambda q, u: q.entities and _CLARIFY.search(u.coded)),
    ("clarify", lambda q, u: q.variables and re.match(r"^(and |so |but |oh |ok |okay )*(was|is|were) (it|that|this) "
                                                      r"(the |my |your )?VAR( \?)?$", u.coded)),
    _why,
    ("clarify", lambda q, u: _CLARIFY.search(u.coded) and re.search(r"\b(which|what|mean)\b", u.plain)),
    ("clarify", lambda q, u: not q.steps and not q.behaviours and
     re.match(r"^(and |so |but |oh |ok |okay )*(was|is) (it|that) (because of |due to |about )?(the |my |your |a |an )", u.plain)),
    ("status", lambda q, u: _STATUS.search(u.coded) or _HOW.search(u.plain)),
    ("command", lambda q, u: q.behaviours and _COMMAND.search(u.coded)),
    ("what_if", lambda q, u: q.steps and ("?" in u.toks or re.search(r"\bif\b|^(and|also|plus) ", u.plain))),
    ("clarify", lambda q, u: q.entities),
]


def _uncertainty_intent(text: str) -> str | None:
    from .uncertain import intent          # "how sure are you?" (docs/uncertainty.md)
    return intent(text)


def analyse(text: str, lex: Lexicon):
    """(tokens, lexicon mentions, quantities, the time named) of an utterance."""
    norm = normalise(text)
    at = _AT.search(norm)
    toks = tokens(_AT.sub(" ", norm) if at else text)
    qty = quantities(toks)
    mentions = [m for m in _match(lex, [stem(t) for t in toks])
                if not any(q.start <= m.start and m.end <= q.end for q in qty)]
    return toks, mentions, qty, at


def understand(text: str, lex: Lexicon) -> Query:
    """Classify one utterance and extract its arguments."""
    norm = normalise(text)
    toks, mentions, qty, at = analyse(text, lex)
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
    q.steps = steps_of(lex, toks, mentions, qty)
    for rule in _RULES:
        intent = rule(q, u) if callable(rule) else (rule[0] if rule[1](q, u) else None)
        if intent:
            q.intent = intent
            break
    return q


def _parameters(lex: Lexicon, text: str, toks, mentions: list[Mention]) -> list[str]:
    """Certified parameters named in the utterance: by id ("d_min", "P.d_min") or as a
    qualified variable ("the minimum separation")."""
    spec = lex.env.spec
    out = [w for pre, w in re.findall(r"(?<![\w.])(p\.)?([a-z_][a-z0-9_]*)\b", text)
           if w in spec.parameters and (pre or "_" in w)]
    for m in mentions:
        if m.kind == "variable":
            out += qualified(lex, m, toks)
    return list(dict.fromkeys(out))
