"""Small, deterministic English for answers: verb forms, numbers, lists, and the style of a
`says` sentence (an instruction to the listener, a statement, or a bare condition).

No model and no dictionary download: a list of common verbs, the irregular past tenses among
them, and the finite verbs and modals that make a clause a statement."""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

VERBS = set("""
accept acknowledge activate adjust advance allow apply approach arm attach avoid back bend
block bring brake call carry catch change check clamp clean clear climb close come confirm
connect continue cool crawl cross cut deactivate deliver descend detach disable disarm
disconnect dock do drive drop eject empty enable engage enter exit fasten feed fetch fill
finish fit fix follow freeze get give go grab grasp grip guide halt hand handle hang hold
home idle insert inspect jog keep land leave let lift load lock look lower maintain make
mind move open operate orbit pack palletize park pass pause pick place plug position
press proceed pull push put raise reach release reload remain remove repeat replace reset
resume retract return reverse ride rotate run secure select send set shake shift show shut
signal sit slide slow sort stack stand start stay steer step stop store stow swap switch
take teach tell tilt transfer travel turn twist unclamp unload unlock unplug use wait
walk warm watch wear weld wipe withdraw work wrap""".split())
IRREGULAR = {
    "be": "was", "bend": "bent", "bring": "brought", "catch": "caught", "come": "came", "cut": "cut",
    "do": "did", "drive": "drove", "feed": "fed", "freeze": "froze", "get": "got", "give": "gave",
    "go": "went", "grind": "ground", "hang": "hung", "hold": "held", "keep": "kept", "lead": "led",
    "leave": "left", "let": "let", "make": "made", "put": "put", "read": "read", "ride": "rode",
    "run": "ran", "send": "sent", "set": "set", "shake": "shook", "shut": "shut", "sit": "sat",
    "slide": "slid", "stand": "stood", "swing": "swung", "take": "took", "teach": "taught",
    "tell": "told", "throw": "threw", "wear": "wore", "withdraw": "withdrew", "wind": "wound",
}
AUX = set("""must mustn't is isn't are aren't was wasn't were weren't should shouldn't shall can cannot
can't could couldn't may might will won't would wouldn't has hasn't have haven't had does doesn't
am needs requires holds stays remains keeps sees reaches exceeds lies moves blocks detects""".split())
OPENERS = {"please", "do", "don't", "dont", "never", "always", "just", "kindly", "only"}
_OBJECT = {"the", "a", "an", "my", "your", "our", "its", "their", "this", "that", "at", "within",
           "away", "out", "off", "back", "sure", "in", "on", "to", "clear", "still", "between",
           "from", "behind", "outside", "inside", "below", "above", "under", "up", "down", "it", "me", "us"}
_PAREN = re.compile(r"\s*(\([^()]*\))\s*$")


def past(verb_phrase: str) -> str:
    """The simple past of a verb phrase: "slow down" -> "slowed down", "stop" -> "stopped"."""
    first, _, rest = verb_phrase.partition(" ")
    w = first.lower()
    if w in IRREGULAR:
        p = IRREGULAR[w]
    elif w.endswith("e"):
        p = w + "d"
    elif len(w) > 1 and w.endswith("y") and w[-2] not in "aeiou":
        p = w[:-1] + "ied"
    elif len(w) > 2 and w[-1] not in "aeiouwxy" and w[-2] in "aeiou" and w[-3] not in "aeiou" \
            and len(re.findall(r"[aeiou]+", w)) == 1:
        p = w + w[-1] + "ed"                           # stop -> stopped, step -> stepped
    else:
        p = w + "ed"
    return p + (" " + rest if rest else "")


PARTICLES = {"down", "up", "on", "off", "back", "out", "away", "over", "in", "going", "forward",
             "ahead", "slowly", "still", "around"}


def is_verb_phrase(text: str) -> bool:
    """ "stop", "slow down", "keep going" (a verb, maybe with a particle), not "teach mode"."""
    words = text.lower().split()
    return bool(words) and words[0] in VERBS and (len(words) == 1 or (len(words) == 2 and words[1] in PARTICLES))


def split_tail(text: str) -> tuple[str, str]:
    """("keep 1.5 m between us", " (you are 4.0 m away)"): a trailing parenthesis apart."""
    m = _PAREN.search(text)
    if m and m.start() > 0:
        return text[:m.start()].rstrip(" ,;"), " " + m.group(1)
    return text.rstrip(" ,;."), ""


def detect_style(text: str, nouns: frozenset = frozenset()) -> str:
    """instruction ("keep 1.5 m between us"), statement ("both curtains must be clear") or
    condition ("effective speed at most 0.25 m/s"). `nouns` are words the envelope uses as
    names (its variables), so "load closed" is about the load, not an order to load."""
    head = re.sub(r"\([^()]*\)", " ", text.lower())
    words = re.findall(r"[a-z][a-z'\-]*", head)
    if not words:
        return "condition"
    w0 = words[0]
    if w0 in OPENERS and w0 != "only":
        return "instruction"
    verb_first = w0 in VERBS and w0 not in nouns and (len(words) == 1 or words[1] not in AUX) \
        and not (len(words) > 1 and words[1].endswith("ed") and words[1] not in _OBJECT)
    finite = any(w in AUX for w in words)
    if verb_first and (not finite or words[1] in _OBJECT):
        return "instruction"
    if finite:
        return "statement"
    return "condition"


@dataclass(frozen=True)
class Clause:
    """One requirement in words, speakable as a reason, a condition or a rule."""
    style: str          # instruction | statement | condition
    head: str
    tail: str = ""      # a trailing parenthesis with the current values

    def reason(self) -> str:
        """After "because": what is needed and is not there."""
        if self.style == "instruction":
            return f"I need you {_infinitive(self.head)}{self.tail}"
        if self.style == "statement":
            return self.head + self.tail
        return f"{self.head} is required{self.tail}"

    def condition(self) -> str:
        """After "if" / "as long as": "you stay within 1 m ...", "both curtains are clear",
        else the rule named as holding."""
        if self.style == "instruction":
            return _second_person(self.head) + self.tail
        plain = indicative(self.head) if self.style == "statement" else _comparative(self.head)
        return (plain or f"\"{self.head}\" holds") + self.tail

    def rule(self) -> str:
        """On its own, as a requirement: "you must keep 1.5 m between us"."""
        if self.style == "instruction":
            return _must(self.head) + self.tail
        return self.head + self.tail

    def request(self) -> str:
        """What to keep doing, asked politely: "stay within 1 m ...", "make sure "..." holds"."""
        if self.style == "instruction":
            head = _strip_opener(self.head)
            m = re.match(r"be (\w+ing)\b", head)
            return ("keep " + head[3:] if m else head) + self.tail      # "be guiding me" -> "keep guiding me"
        return f"make sure \"{self.head}\" keeps holding{self.tail}"


_PLURAL_HINTS = {"both", "all", "they", "we", "you", "these", "those"}
_ADVERBS = {"still", "always", "also", "only", "then", "now"}
_COMPARATIVE = re.compile(r"^(.+?) (at most|at least|no more than|no less than|less than|more than|below|above|"
                          r"under|over|within|between|up to) (.+)$")
_DETERMINERS = {"the", "my", "your", "a", "an", "its", "our", "their", "this", "that", "both", "all", "each", "every"}


def indicative(head: str) -> str | None:
    """A "must" statement as a plain one: "both curtains must be clear" -> "both curtains are
    clear", "I must still see you" -> "I still see you"; None when there is no "must"."""
    m = re.match(r"^(.*?)\bmust( not)?((?: (?:%s))*) (\w+)(.*)$" % "|".join(_ADVERBS), head)
    if not m or not m.group(1).strip():
        return None
    subject, neg, adverbs, verb, rest = m.group(1).strip(), m.group(2), m.group(3), m.group(4), m.group(5)
    words = subject.lower().split()
    first, last = words[0], words[-1]
    person = "I" if subject == "I" else "you" if first in ("you", "we", "they") and len(words) == 1 else \
        "plural" if first in _PLURAL_HINTS or (last.endswith("s") and not last.endswith(("ss", "'s", "us", "is"))) else "it"
    if verb == "be":
        be = {"I": "am", "you": "are", "plural": "are", "it": "is"}[person]
        return f"{subject} {be}{' not' if neg else ''}{adverbs}{rest}"
    if neg:
        return f"{subject} {'does' if person == 'it' else 'do'} not{adverbs} {verb}{rest}"
    if person == "it":
        verb = verb + ("es" if verb.endswith(("s", "sh", "ch", "x", "o")) else "s") \
            if not (verb.endswith("y") and verb[-2:-1] not in "aeiou") else verb[:-1] + "ies"
    return f"{subject}{adverbs} {verb}{rest}"


def _comparative(head: str) -> str | None:
    """ "effective speed at most 0.25 m/s" -> "the effective speed is at most 0.25 m/s"."""
    m = _COMPARATIVE.match(head)
    if not m or " " in m.group(1) and any(w in AUX for w in m.group(1).lower().split()):
        return None
    subject = m.group(1)
    if subject.split()[0].lower() not in _DETERMINERS:
        subject = "the " + subject
    return f"{subject} is {m.group(2)} {m.group(3)}"


def _strip_opener(head: str) -> str:
    for w in ("please ", "kindly ", "just ", "always "):
        if head.lower().startswith(w):
            return head[len(w):]
    return head


def _negated(head: str) -> tuple[str, str] | None:
    """("not", rest) for "do not X" / "don't X", ("never", rest) for "never X"."""
    h = head.lower()
    for pre, word in (("do not ", "not"), ("don't ", "not"), ("dont ", "not"), ("never ", "never")):
        if h.startswith(pre):
            return word, head[len(pre):]
    return None


def _infinitive(head: str) -> str:
    head = _strip_opener(head)
    neg = _negated(head)
    return f"{neg[0]} to {neg[1]}" if neg else f"to {head}"


def _second_person(head: str) -> str:
    head = _strip_opener(head)
    neg = _negated(head)
    if neg:
        return f"you {'do not' if neg[0] == 'not' else 'never'} {neg[1]}"
    if head.lower().startswith("be "):
        return "you are " + head[3:]
    return "you " + head


def _must(head: str) -> str:
    head = _strip_opener(head)
    neg = _negated(head)
    return f"you must {neg[0]} {neg[1]}" if neg else f"you must {head}"


def num(v) -> str:
    """A reading for people: 0.35, 1.5, 1e+308, yes / no (never True / False)."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "not a number" if math.isnan(v) else ("infinity" if v > 0 else "minus infinity")
        if v != 0 and (abs(v) >= 1e6 or abs(v) < 0.01):
            return f"{v:.3g}"
        return f"{v:.2f}".rstrip("0").rstrip(".") if abs(v) < 1000 else f"{v:.0f}"
    if isinstance(v, int) and abs(v) >= 10 ** 9:
        return f"{v:.3g}"
    if v is None:
        return "missing"
    return str(v).replace("_", " ")


def join(items, word: str = "and") -> str:
    items = [i for i in items if i]
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + f" {word} " + items[-1]


def cap(s: str) -> str:
    return s[:1].upper() + s[1:]
