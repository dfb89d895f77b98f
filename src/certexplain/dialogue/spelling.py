"""How people type: chat shorthand, filler words and misspellings, made into the words the
parser knows, deterministically and offline.

A misspelled word is replaced by the one word of the vocabulary (the envelope's lexicon and
spec words, the parser's cue words, a general English list) within a small optimal-string-
alignment Damerau-Levenshtein distance of it (1 for words of 4-6 letters, 2 from 7; a
transposition only for 3 letters); a word with two equally near candidates is left alone."""
from __future__ import annotations

import re

from .grammar import IRREGULAR, VERBS
from .words import NUMBERS, UNITS, stem, tokens

SHORTHAND = {
    "u": "you", "ya": "you", "yu": "you", "ur": "your", "yr": "your", "r": "are", "pls": "please",
    "plz": "please", "plez": "please", "thx": "thanks", "ty": "thanks", "cuz": "because",
    "coz": "because", "bc": "because", "bcoz": "because", "cos": "because", "wat": "what",
    "wut": "what", "wht": "what", "k": "ok", "kk": "ok", "okey": "okay", "gonna": "going to",
    "wanna": "want to", "gotta": "got to", "dunno": "do not know", "abt": "about", "rn": "right now",
    "b4": "before", "howcome": "how come", "whyd": "why did", "whatd": "what would", "aint": "is not",
    "ain't": "is not", "wouldve": "would have", "couldve": "could have", "wheres": "where is",
    "whos": "who is", "who's": "who is", "theres": "there is", "there's": "there is", "ill": "i will",
    "youre": "you are", "theyre": "they are", "hes": "he is", "shes": "she is", "til": "until",
    "dont": "do not", "doesnt": "does not", "didnt": "did not", "isnt": "is not", "arent": "are not",
    "wasnt": "was not", "werent": "were not", "cant": "can not", "wont": "will not", "wouldnt": "would not",
    "couldnt": "could not", "shouldnt": "should not", "havent": "have not", "hasnt": "has not",
    "im": "i am", "ive": "i have", "whats": "what is", "thats": "that is", "lets": "let us",
    "till": "until", "hw": "how", "vis": "visibility", "doin": "doing", "goin": "going", "sec": "second",
    "meter": "metre", "meters": "metres", "thru": "through", "tho": "though",
}
# words and phrases that carry nothing (removed before parsing; "tell me more" is kept)
_FILLER = re.compile(
    r"^(?:(?:hey|hi|hello|yo|oi|ok|okay|so|well|um+|uh+|erm+|hm+|right|listen|look|robot|buddy|mate|pal|"
    r"dude|man|sir|boss)\b[\s,!.]*)+(?=\S)|"
    r"(?:^|(?<=\s))like,\s*|"
    r"\b(?:um+|uh+|erm+|hm+|basically|actually|honestly|you know,?|i mean,|kinda|kind of|sort of|"
    r"i guess|i wonder|i wanna know|i want to know|i would like to know|i would like to ask|"
    r"(?:can|could|would) you (?:please )?(?:tell|explain to) me(?= (?:why|what|how|when|who|if|whether|which))|"
    r"please tell me(?= (?:why|what|how|when|who|if|whether|which))|tell me(?= (?:why|what|how|when|who|whether|which)))\b[\s,]*")
GENERAL = set("""
a about above after again against all almost already also always am an and another any anyone
anything anyway are area around as ask asked at away back bad be because been before behind being
below beside best better between beam beams both but by came can cannot car careful carry case
cause change check clear close closer come coming could danger dangerous did do does doing done
down drive each early either else enough even ever every everyone everything exactly far farther
fast faster feel few fine first for forward from front full further get gets give go going gone good
got guess had happen happened happening has have having he hear help her here hey him his hold how
however i if in instead into is it its just keep kind know last later least leave left less let
like little long look lot make many may maybe me mean means meant metre metres might mind mine more
most much must my near need needs never new next no nobody none nope not nothing now of off ok okay
on once one only or other our out over own part please point probably problem put quite rather
reading readings really reason right robot safe safety said same say see seen seems set she should
side since site slowly so some someone something soon sorry still stop such sure take tell than thank
thanks that the their them then there these they thing things think this those though through time
to today too toward towards try turn two under until up us very wait want was way we well went were
what whatever when where whether which while who whole why will with within without won worker work
working would yeah yes yet you your yours zone zones holdup issue wrong matter going okay hurry
limit limits threshold thresholds rule rules setting settings parameter parameters minimum maximum
lower raise reduce increase decrease shrink smaller bigger larger disable enable ignore override
bypass skip turn switch adjust change set make remove drop loosen relax tighten widen narrow
doubled halved tripled twice half double triple times higher lower bigger smaller worse dropped
fell rose increased decreased went became gotten again instead else sure certain confident
guiding following moving blocking waiting doing stopping going slowing past way manually hand signal
signals pretend same stayed stays remained remains unchanged usual normal open opened closed shut
locked unlocked released pressed held holding pushed pulled bit tad slightly touch couple few lot
little more less much further farther nearer closer quick quickly slow slowly fine improve improved
improves improving climbed jumped changed worsened worsen gone gotten went stayed fixable fixability
core cores margin margins digest candidate satisfied violated sufficient binding active""".split())
# past forms people use in what-ifs, as the base forms the lexicon's phrases have
PAST_BASE = {"came": "come", "stood": "stand", "took": "take", "drove": "drive", "held": "hold"}


# everyday phrasings -> the phrase a lexicon is likely to list; used only when the envelope's
# lexicon has the replacement and not the words said
SYNONYMS = [
    (r"\b(?P<who>i|we|he|she|they|you|worker|operator|person) (?:\w+ )?(?:walk|walked|walking|stroll|strolled|"
     r"wander|wandered|shift|shifted|went|go|get|got|moved|move)(?: \w+)? (?:away|back|off)\b", "\\g<who> step back"),
    (r"^(?:walk|stroll|get|move) (?:away|back|off)\b", "step back"),
    (r"\b(?:retreat|retreated|retreating|backed off|backed away)\b", "step back"),
    (r"\b(?P<who>i|we|he|she|they|you|worker|operator|person) (?:\w+ )?(?:walk|walked|walking|came|come|coming|"
     r"get|got|move|moved|step|stepped|go|went) (?:nearer|near|towards you|toward you|up to you|over to you|"
     r"in closer)\b", "\\g<who> come closer"),
    (r"\b(?:walked|walking|walk|came|coming|got|getting) closer\b", "come closer"),
    (r"\b(?:speed up|hurry up|hurry|go quicker|go quick|get going|get a move on|move it|go go go|go go)\b", "go faster"),
    (r"\b(?:do not|dont|don't) (?:stop|pause|halt)\b", "keep going"),
    (r"\b(?:keep moving|keep driving|keep working|keep on going|move along|carry on moving)\b", "keep going"),
    (r"\b(?:start moving|start again|get moving|move again|go again now)\b", "resume"),
    (r"\b(?:lead|guiding|guide|signal) (?:it|the robot|the arm) (?:through|past|around)\b", "guide you past"),
    (r"\bfollow (?:after )?me\b", "follow me"),
]


def synonyms(text: str, lex) -> str:
    """Everyday phrasings replaced by a phrase of the envelope's lexicon meaning the same,
    where the lexicon has that phrase and does not have what was said."""
    from .understand import _match
    for pat, rep in SYNONYMS:
        m = re.search(pat, text)
        if m is None:
            continue
        who = m.groupdict().get("who")
        said = tokens(m.group(0))[1 if who else 0:]
        known = _match(lex, [stem(t) for t in said])
        if known and known[0].start == 0 and known[0].end == len(said):
            continue                                   # the lexicon knows the words said
        new = tokens(re.sub(r"\\g<\w+> ?", "", rep))
        hit = _match(lex, [stem(t) for t in new])
        if hit and hit[0].start == 0 and hit[0].end == len(new):
            text = text[:m.start()] + m.expand(rep) + text[m.end():]
    return text


def damerau(a: str, b: str, cap: int = 3) -> int:
    """Optimal string alignment distance (insert, delete, substitute, swap two neighbours),
    cut off above `cap`."""
    if abs(len(a) - len(b)) > cap:
        return cap + 1
    prev2, prev = None, list(range(len(b) + 1))
    for i in range(1, len(a) + 1):
        cur = [i] + [0] * len(b)
        for j in range(1, len(b) + 1):
            cost = 0 if a[i - 1] == b[j - 1] else 1
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                cur[j] = min(cur[j], prev2[j - 2] + 1)
        prev2, prev = prev, cur
        if min(cur) > cap:
            return cap + 1
    return prev[-1]


def cue_words() -> set[str]:
    """The literal words of the parser's cue patterns and word lists."""
    import importlib
    from . import asking, steps
    understand = importlib.import_module(__package__ + ".understand")
    out = set()
    for name in dir(understand):
        obj = getattr(understand, name)
        if isinstance(obj, re.Pattern):
            out.update(re.findall(r"[a-z]{2,}", re.sub(r"\\[a-zA-Z]", " ", obj.pattern)))
    out.update(understand._GO)
    out.update(asking._CUE_WORDS)
    out.update(steps.ASSIGN_WORDS)
    out.update(steps.TRUTH)
    from .relative import DOWN, FACTORS, UP
    out.update(UP | DOWN | set(FACTORS))
    out -= {"BEH", "ENT", "VAR", "ACT", "NUM"}
    return {w for w in out if w.isalpha()}


class Vocabulary:
    """The words this envelope's dialogue knows, for spelling correction."""

    def __init__(self, lex):
        spec = lex.env.spec
        words = set(GENERAL) | cue_words() | set(VERBS) | set(IRREGULAR.values()) | set(NUMBERS) \
            | {u for u in UNITS if u.isalpha()} | set(SHORTHAND.values()) | set(PAST_BASE)
        lexical = set()
        for p in lex.phrases:
            lexical.update(p.stems)
        texts = [b.replace("_", " ") for b in spec.behaviours] + [v.replace(".", " ").replace("_", " ")
                                                                    for v in list(spec.variables) + list(spec.defines)]
        texts += [c.says or "" for c in spec.constraints.values()]
        texts += [p.doc or "" for p in spec.parameters.values()] + [v.doc or "" for v in spec.variables.values()]
        texts += [e.name for e in lex.entities.values()] + [w for e in lex.entities.values() for w in e.words]
        texts += [w for a in lex.actions.values() for w in a.words]
        texts += [f.get(k, "") for f in lex.forms.values() for k in ("name", "verb", "said")]
        texts += [x for w in lex.variables.values() for x in (w.true or "", w.false or "")]
        for vname, var in spec.variables.items():
            if var.type.kind == "enum":
                texts += [x.replace("_", " ") for x in var.type.values]
        texts += list(_strings(spec.lexicon or {}))
        texts += [x.replace("_", " ") for x in list(spec.parameters) + list(spec.constraints)]
        for t in texts:
            words.update(x for x in tokens(t) if x.isalpha())
        self.words = {w for w in words if w.isalpha()}
        self.stems = {stem(w) for w in self.words} | lexical
        self._by_len: dict[int, list[str]] = {}
        for w in sorted(self.words):
            self._by_len.setdefault(len(w), []).append(w)

    def known(self, word: str) -> bool:
        return len(word) < 2 or word in self.words or stem(word) in self.stems

    def correct(self, word: str) -> str | None:
        """The one vocabulary word a misspelled `word` means, else None."""
        if not word.isalpha() or self.known(word) or len(word) < 3:
            return None
        n = len(word)
        cap = 1 if n <= 6 else 2
        best, hits = cap + 1, []
        for m in range(n - cap, n + cap + 1):
            for w in self._by_len.get(m, ()):
                if n == 3 and sorted(w) != sorted(word):
                    continue                           # 3 letters: a swap only ("teh")
                d = damerau(word, w, cap)
                if d < best:
                    best, hits = d, [w]
                elif d == best and d <= cap:
                    hits.append(w)
        if best > cap:
            return None
        roots = {stem(w) for w in hits}
        if len(roots) > 1:                             # a swap of two letters is the likeliest slip
            hits = [w for w in hits if sorted(w) == sorted(word)]
            roots = {stem(w) for w in hits}
        return hits[0] if len(roots) == 1 else None


def _strings(x):
    """Every string in a nested table (the raw [lexicon])."""
    if isinstance(x, str):
        yield x
    elif isinstance(x, dict):
        for k, v in x.items():
            yield from _strings(k)
            yield from _strings(v)
    elif isinstance(x, list):
        for v in x:
            yield from _strings(v)


def vocabulary(lex) -> Vocabulary:
    """The lexicon's vocabulary, built once per lexicon."""
    v = getattr(lex, "_vocabulary", None)
    if v is None:
        v = lex._vocabulary = Vocabulary(lex)
    return v


_WORD = re.compile(r"[A-Za-z][A-Za-z']*")


def tidy(text: str, lex) -> tuple[str, dict[str, str]]:
    """The utterance with shorthand spelled out, filler dropped and misspellings corrected;
    and the corrections made ({typed: read as})."""
    t = text.replace("\u2019", "'").replace("\u2018", "'")
    fixes: dict[str, str] = {}
    vocab = vocabulary(lex)

    def word(m: re.Match) -> str:
        w = m.group(0)
        low = w.lower()
        if low in SHORTHAND and not (low in ("r", "k", "u") and _single_letter_variable(lex, low)):
            return SHORTHAND[low]
        if low in PAST_BASE:
            return PAST_BASE[low]
        if low.strip("'") != low or "'" in low:
            return w
        fix = vocab.correct(low)
        if fix is not None:
            fixes[low] = fix
            return fix
        return w

    t = _WORD.sub(word, t)
    if re.match(r"\s*y\b(?!\s*(?:=|is\b|was\b|were\b|be\b|to\b|of\b|at\b|$))", t, re.I):
        t = re.sub(r"^\s*y\b", "why", t, flags=re.I)
    low = t.lower()
    for _ in range(3):
        new = _FILLER.sub("", low)
        if new == low:
            break
        low = new
    low = re.sub(r"\b(\d+(?:\.\d+)?) ?x\b(?= as\b)", r"\1 times", low)        # "2x as far"
    low = synonyms(low, lex)
    return low.strip() or text.lower().strip(), fixes


def _single_letter_variable(lex, w: str) -> bool:
    return any(v.split(".")[-1] == w for v in lex.env.spec.variables)
