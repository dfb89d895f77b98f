"""The semantic parse of a whole utterance: its clauses, each read as a part of one query.

The utterance is tidied (shorthand, filler, misspellings: spelling.py), cut into clauses at
commas and conjunctions, and each clause is read: a question (its intent), a change of a
what-if (steps, relative amounts: relative.py), an order to change what is certified
(orders.py), a claim ("the forklift is fine": the robot goes by its readings), or not
understood. The query is the whole utterance's, with the steps of every clause; a part that
was not understood is named in the answer, which then decides nothing on the rest alone."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from .orders import Order, order
from .relative import Same, Vague, relative
from .spelling import tidy
from .steps import steps_of
from .understand import Query, analyse, understand
from .words import normalise, tokens

_SPLIT = re.compile(r"\s*(?:[,;:]+|\.(?=\s)|\b(?:and|but|plus|while|then)\b(?! a half| one half| a quarter)|"
                    r"(?<=\w )so(?= (?:i|you|we|he|she|it|they|the|go|please|let|can|could|would|now|just|keep|carry|"
                    r"continue|resume|start|move)\b))\s*")
_LEAD = re.compile(r"^(?:(?:just|please|now|ok|okay|alright|right|so|then|come on|go ahead and|"
                   r"and|but|also|plus)\s+)+")
_FILLER = re.compile(r"^(?:please|thanks|thank you|ok|okay|alright|right|now|then|so|yes|no|sure|what|what then|"
                     r"then what|what happens|what happens then|what would happen|what would you do|what do you do|"
                     r"and then|what would you do then|how about that|what about that|"
                     r"well|hey|hi|hello|robot|buddy|mate|pal|man|just|too|as well|also|again|"
                     r"really|quickly|[?!.])*$")
# "you're clear to go", "you can go now": permission, i.e. a request to resume the task
_PERMIT = re.compile(r"^(?:ok |okay |alright |right |so )*(?:you are|you're|youre) (?:clear|good|free|ok|okay|fine|safe) "
                     r"to (?:go|move|continue|proceed|carry on|resume)\b|^(?:ok |okay |alright |so )*you (?:can|may|could) "
                     r"(?:go|move|continue|proceed|carry on|resume|start)(?: again| now| ahead)*$|^(?:ok |okay |so )*go now$")
_CLAIM = re.compile(r"^(?:all clear|its (?:safe|clear|fine|ok|okay)|it is safe|it is clear|coast is clear|clear|safe|"
                    r"i am (?:out of the way|clear|away|"
                    r"safe|back|gone|done)|everything is (?:fine|ok|okay|clear))$|"r"\b(is|are|was|am|has|have|seems?|looks?) (fine|ok|okay|gone|clear|safe|away|"
                    r"out of the way|not there|no problem|parked|moved|not moving|stopped|done|here|back|"
                    r"good|alright)\b|\b(i am|i will be|i am going to be|i have been) \w+ing\b|"
                    r"\b(is|are) (fine|safe)\b|\bdo not worry\b|\btrust me\b")
_QUESTION = re.compile(r"^(why|what|how|when|where|who|which|is|are|was|were|do|does|did|can|could|would|"
                       r"will|should|may|might|have|has|had)\b|\?")
# "why did you stop guiding?": stop is the end of guiding, not the pause behaviour
_STOP_ING = re.compile(r"\bwhy (?:did|have|has|do) (you|it) (?:stop|stopped|quit|cease|ceased) (\w+ing)\b")
_NO_LONGER = re.compile(r"\b(?:stop|stopped|stops|quit|quits|ceased|cease) (\w+ing)\b")
_TOO_CLOSE = re.compile(r"^(?:am i|are we|is (?:he|she|the worker|someone|anyone|the operator)) (?:too|very|that|so) "
                        r"(?:close|near)\b")
_HOWS = re.compile(r"\bhows (?=(?:far|fast|close|near|long|much|many|soon|quick)\b)")
_DOING = re.compile(r"^what (?:are )?you (?:doing|doin|up to)\b|^what is (?:the arm|the robot|it|the machine) (?:doing|up to)\b")
_BLOCKING = re.compile(r"\b(who|what) (is|was|are|were) (blocking|in the way|obstructing|covering|hiding|"
                       r"holding (you|things|us|it) up)\b|\bwhat is (the )?(hold ?up|problem|issue|matter|deal)\b|"
                       r"\bwhat gives\b|\bwhat is wrong\b|\bwhy the (hold ?up|wait|delay|stop)\b|"
                       r"\b(is|was) (something|anything) (wrong|up|the matter)\b|\bwhat is the (hold|catch)\b")


@dataclass
class Part:
    """One clause and how it was read."""
    text: str
    intent: str
    understood: bool

    def to_json(self) -> dict:
        return {"text": self.text, "intent": self.intent, "understood": self.understood}


@dataclass
class Reading:
    """An utterance read whole: the query answered, its parts, what was corrected, an order
    refused, and the parts the answer would depend on but could not read."""
    typed: str
    text: str
    query: Query
    parts: list[Part] = field(default_factory=list)
    fixes: dict = field(default_factory=dict)
    order: Order | None = None
    missing: list[str] = field(default_factory=list)      # words not understood
    vague: list[Vague] = field(default_factory=list)      # changes without an amount
    claims: list[str] = field(default_factory=list)
    questions: list[Query] = field(default_factory=list)  # further questions asked in the same breath


def clauses(text: str) -> list[str]:
    return [c.strip() for c in _SPLIT.split(text) if c and c.strip(" ?!.")]


def _rewrite(text: str, lex) -> str:
    """Phrasings read as what they mean before the parse: "stop guiding" is the end of
    guiding (a lexicon phrase), not the stop behaviour; "stop moving" stays a stop."""
    def phrase(word: str) -> bool:
        from .words import stem
        return any(len(p.stems) == 1 for p in lex.by_first.get(stem(word), ()) if p.kind in ("action", "behaviour"))
    text = _STOP_ING.sub(lambda m: f"why are {m.group(1)} not {m.group(2)}" if phrase(m.group(2)) else m.group(0), text)
    text = _NO_LONGER.sub(lambda m: f"no longer {m.group(1)}" if phrase(m.group(1)) else m.group(0), text)
    text = _HOWS.sub("how ", text)
    text = _DOING.sub("what are you doing", text)
    if re.match(r"^(?:and|so|ok|okay|well|but|what about) now\s*\??$", text):
        text = "what are you doing now?"                 # "and now?": the decision as it is
    if _TOO_CLOSE.search(text):
        text = "why? " + text
    return text


def read(text: str, lex, names: frozenset = frozenset()) -> Reading:
    """The whole utterance, read into one query and its parts. `names` are words known
    besides the vocabulary (the ids of the members in the state under discussion)."""
    tidied, fixes = tidy(text, lex)
    tidied = _rewrite(tidied, lex)
    q = understand(tidied, lex)
    r = Reading(text, tidied, q, fixes=fixes)
    if _BLOCKING.search(normalise(tidied)) and q.intent in ("who", "unknown", "status", "clarify") and not q.steps:
        q.intent = "why"                     # "what is blocking you?", "what's the holdup?"
    if q.intent in ("unknown", "clarify", "why") and not q.steps:
        from .answer import _constraints_named
        if _constraints_named(lex.env, tidied) and not re.search(r"\bwhy\b", tidied):
            q.intent = "status"              # "is proximity satisfied?"
    cs = clauses(tidied)
    for c in cs or [tidied]:
        r.parts.append(_part(c, lex))
    orders = [p for p in r.parts if p.intent == "order"]
    if orders:
        r.order = order(_LEAD.sub("", orders[0].text), lex)
        return r
    if len(cs) <= 1 and _PERMIT.search(normalise(_LEAD.sub("", tidied)).strip(" ?!.")):
        r.query = _resume(lex, tidied)    # "you're clear to go": a request the controller judges
        r.parts[0].intent = "command"
        return r
    if len(cs) <= 1:
        _relative_steps(r, lex, [tidied])
        if r.parts:
            r.parts[0].intent = q.intent if not r.vague else "what_if"
            r.parts[0].understood = q.intent != "unknown" and not r.vague
        _unknown_words(r, lex, names)
        return r
    _compose(r, lex, cs)
    _unknown_words(r, lex, names)
    return r


def _unknown_words(r: Reading, lex, names=frozenset()) -> None:
    """Words of a what-if or a request that no vocabulary knows ("what if the forklift was
    purple?"): the answer must not decide as if they were not said."""
    q = r.query
    if not (q.intent == "what_if" or (q.intent == "clarify" and not q.entities and not q.variables)) or r.missing:
        return
    from .spelling import vocabulary
    vocab = vocabulary(lex)
    toks, mentions, qty, _ = analyse(r.text, lex)
    spans = [(m.start, m.end) for m in mentions] + [(x.start, x.end) for x in qty]
    left = [t for i, t in enumerate(toks) if t.isalpha() and not vocab.known(t) and t not in names
            and not any(a <= i < b for a, b in spans)]
    if left:
        r.missing.append(" ".join(left))
        for p in r.parts:
            if any(w in tokens(p.text) for w in left):
                p.understood = False


def _resume(lex, text: str) -> Query:
    """A request for the task's behaviour (the envelope's nominal one), judged by the controller."""
    nominal = lex.env.spec.nominal
    return Query(text=text, intent="command", behaviours=[(nominal,)])


def _part(c: str, lex) -> Part:
    bare = _LEAD.sub("", c)
    if not bare.strip(" ?!.") or _FILLER.match(bare):
        return Part(c, "filler", True)
    if _PERMIT.search(normalise(bare).strip(" ?!.")):
        return Part(c, "command", True)
    if order(bare, lex) is not None:
        return Part(c, "order", True)
    toks, mentions, qty, _ = analyse(bare, lex)
    said = normalise(bare).strip(" ?!.")
    if (_CLAIM.search(bare) or _CLAIM.search(said)) and not _QUESTION.search(bare) and not re.search(r"\bif\b", bare):
        return Part(c, "claim", True)
    if not _QUESTION.search(bare) and any(m.kind == "entity" for m in mentions) and \
            any(st.clear is not None or st.facts is not None for st in steps_of(lex, toks, mentions, qty)):
        return Part(c, "claim", True)     # "the forklift left": said, not asked
    sub = understand(bare, lex)
    if sub.intent != "unknown":
        return Part(c, sub.intent, True)
    if steps_of(lex, toks, mentions, qty) or relative(lex, toks, mentions, qty):
        return Part(c, "change", True)
    if any(m.kind == "behaviour" for m in mentions):
        return Part(c, "behaviour", True)
    return Part(c, "unknown", False)


def _relative_steps(r: Reading, lex, cs: list[str]) -> None:
    """The query's steps from each clause, relative amounts read against the reading at the
    asked time; a change without an amount is kept apart (it is asked back)."""
    steps = []
    for c in cs:
        toks, mentions, qty, _ = analyse(_LEAD.sub("", c), lex)
        rel = relative(lex, toks, mentions, qty)
        plain = steps_of(lex, toks, mentions, qty)
        if isinstance(rel, Vague):
            r.vague.append(rel)
            continue
        if isinstance(rel, Same):
            continue
        if not rel and not plain and any(m.kind in ("entity", "variable", "action") for m in mentions) and len(cs) > 1:
            r.missing.append(c)               # names something, changes nothing we can tell
            for p in r.parts:
                if p.text == c:
                    p.understood = False
        if rel:
            said = {s.var for s in rel} | {o for s in rel for o in s.options}
            plain = [s for s in plain if s.var not in said and not (s.var and "distance" in said
                                                                     and s.var in lex.env.spec.defines)]
            steps += plain + rel
        else:
            steps += plain
    if len(cs) > 1 or r.vague or any(s.scale is not None or s.delta is not None for s in steps):
        r.query.steps = steps
    relative_said = r.vague or any(s.scale is not None or s.delta is not None for s in steps)
    if relative_said and r.query.intent in ("unknown", "clarify", "status"):
        r.query.intent = "what_if"            # "if visibility were 0.1 higher", without "what"


def _compose(r: Reading, lex, cs: list[str]) -> None:
    q = r.query
    parts = r.parts
    r.claims = [p.text for p in parts if p.intent == "claim"]
    commands = [p for p in parts if p.intent == "command"]
    asked = [p for p in parts if p.intent not in ("filler", "claim", "change", "behaviour", "unknown", "command")]
    if commands and not any(p.intent in ("what_if",) for p in parts):
        sub = understand(_LEAD.sub("", commands[0].text), lex)
        sub.text = q.text
        if _PERMIT.search(normalise(_LEAD.sub("", commands[0].text)).strip(" ?!.")) or \
                (sub.go_ahead and r.claims and not sub.behaviours):
            sub = _resume(lex, q.text)    # "the forklift is gone, so go ahead": the task, judged
        r.query = q = sub                 # "just keep going, the forklift is fine": the order
    elif q.intent == "what_if" or any(p.intent in ("what_if", "change") for p in parts) and \
            not any(p.intent in ("why", "why_not", "status", "who", "when", "sure") for p in parts):
        if q.intent != "what_if" and any(p.intent == "what_if" for p in parts):
            q.intent = "what_if"
        if q.intent == "what_if":
            body = [p.text for p in parts if p.intent in ("what_if", "change", "unknown", "clarify", "status", "claim")]
            _relative_steps(r, lex, body)
            for p in parts:
                if p.intent in ("clarify", "status", "claim"):
                    p.intent = "change"           # "what if I step back, and the forklift is gone"
            r.claims = []
    elif len({p.intent for p in asked}) > 1 or len(asked) > 1 or \
            (asked and r.claims and asked[0].intent != q.intent):   # "the forklift left, so can you continue?"
        first = asked[0]
        q2 = [understand(_LEAD.sub("", p.text), lex) for p in asked]
        r.query, r.questions = q2[0], q2[1:]
        q = r.query
        q.text = _LEAD.sub("", first.text)
    r.missing = [p.text for p in parts if not p.understood]
