"""Words: normalising an utterance, stemming, spelled-out numbers and units.

Deliberately small and deterministic: the same function normalises the lexicon's
phrases and the user's words, so matching is on equal stems."""
from __future__ import annotations

import re
from dataclasses import dataclass

_CONTRACTIONS = [
    (r"\b(do|does|did|is|are|was|were|would|could|should|have|has|had|must|need)nt\b", r"\1 not"),
    (r"\bcant\b", "can not"), (r"\bwont\b", "will not"), (r"\bwhats\b", "what is"),
    (r"\bthats\b", "that is"), (r"\blets\b", "let us"), (r"\bim\b", "i am"),
    (r"\bwheres\b", "where is"), (r"\bhows\b", "how is"),
    (r"\bcan'?t\b", "can not"), (r"\bwon'?t\b", "will not"), (r"\bshan'?t\b", "shall not"),
    (r"n't\b", " not"), (r"\blet'?s\b", "let us"), (r"'re\b", " are"), (r"'ll\b", " will"),
    (r"'ve\b", " have"), (r"'d\b", " would"), (r"\bi'?m\b", "i am"), (r"'s\b", " is"),
]
_NUMBER = r"(?:\d+(?:\.\d*)?|\.\d+)(?:e[+-]?\d+)?"          # 3, 0.5, .5, 1e-3, 2.5e+4
_TOKEN = re.compile(r"[a-z_][a-z0-9_]*(?:\.[a-z_][a-z0-9_]*)+|(?<![\w.])-?" + _NUMBER + "|" + _NUMBER
                    + r"|[a-z]+|[=<>%?!]")

NUMBERS = {"zero": 0, "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6,
           "seven": 7, "eight": 8, "nine": 9, "ten": 10, "eleven": 11, "twelve": 12,
           "thirteen": 13, "fourteen": 14, "fifteen": 15, "sixteen": 16, "seventeen": 17,
           "eighteen": 18, "nineteen": 19, "twenty": 20, "thirty": 30, "forty": 40,
           "fifty": 50, "hundred": 100, "half": 0.5, "quarter": 0.25, "couple": 2}

# unit word -> (canonical unit, factor to it)
UNITS = {"m": ("m", 1.0), "metre": ("m", 1.0), "metres": ("m", 1.0), "meter": ("m", 1.0),
         "meters": ("m", 1.0), "mtr": ("m", 1.0), "cm": ("m", 0.01), "centimetre": ("m", 0.01),
         "centimetres": ("m", 0.01), "centimeter": ("m", 0.01), "centimeters": ("m", 0.01),
         "mm": ("m", 0.001), "millimetres": ("m", 0.001), "millimeters": ("m", 0.001),
         "step": ("m", 0.75), "steps": ("m", 0.75), "pace": ("m", 0.75), "paces": ("m", 0.75),
         "foot": ("m", 0.3048), "feet": ("m", 0.3048), "ft": ("m", 0.3048),
         "kg": ("kg", 1.0), "kilo": ("kg", 1.0), "kilos": ("kg", 1.0), "kilograms": ("kg", 1.0),
         "percent": ("%", 0.01), "%": ("%", 0.01), "s": ("s", 1.0), "seconds": ("s", 1.0),
         "second": ("s", 1.0), "sec": ("s", 1.0)}
_SPEED = ("mps", "m/s")


def normalise(text: str) -> str:
    """Lower case, straight quotes, contractions expanded, hyphens and slashes as spaces."""
    t = text.lower().replace("\u2019", "'").replace("\u2018", "'").replace("`", "'")
    t = t.replace("m/s", " mps ").replace("metres per second", " mps ").replace("meters per second", " mps ")
    for pat, rep in _CONTRACTIONS:
        t = re.sub(pat, rep, t)
    t = re.sub(r"(?<=[a-z])-(?=[a-z])", " ", t)
    t = re.sub(r"(?<=\d)(?!e[+-]?\d)(?=[a-z%])", " ", t)   # "2m" -> "2 m", "70%" -> "70 %"; not 1e-3
    return t


def tokens(text: str) -> list[str]:
    return _TOKEN.findall(normalise(text))


_KEEP = {"speed", "need", "feed", "red", "bed", "this", "was", "has", "is", "us", "yes", "bus",
         "less", "across", "towards", "always", "series"}


def stem(word: str) -> str:
    """A crude, stable stem: stopped/stopping/stops -> stop, paused/pausing -> paus."""
    w = word
    if "." in w or not w.isalpha() or w in _KEEP:
        return w
    for suffix, min_len in (("ingly", 7), ("ing", 5), ("ed", 4), ("ly", 6), ("es", 5), ("s", 4)):
        if w.endswith(suffix) and len(w) >= min_len and not w.endswith("ss"):
            w = w[: -len(suffix)]
            break
    if len(w) > 3 and w[-1] == w[-2] and w[-1] in "bdgmnpt":
        w = w[:-1]
    if len(w) > 3 and w.endswith("e"):
        w = w[:-1]
    return w


def stems(text: str) -> tuple[str, ...]:
    return tuple(stem(t) for t in tokens(text))


@dataclass(frozen=True)
class Quantity:
    value: float
    unit: str | None          # canonical unit ("m", "kg", "%", "mps") or None
    start: int                # token span [start, end)
    end: int


def _number_at(toks: list[str], i: int) -> tuple[float, int] | None:
    """A number starting at token i (digits or words, "one and a half", "half a"), with its end."""
    t = toks[i]
    if re.fullmatch("-?" + _NUMBER, t):
        v, j = float(t), i + 1
    elif t in NUMBERS:
        v, j = float(NUMBERS[t]), i + 1
        if t == "half" and j < len(toks) and toks[j] in ("a", "an"):
            j += 1                                      # "half a metre"
        elif t == "couple" and j < len(toks) and toks[j] == "of":
            j += 1
        elif t in ("twenty", "thirty", "forty", "fifty") and j < len(toks) and toks[j] in NUMBERS \
                and NUMBERS[toks[j]] < 10:
            v += NUMBERS[toks[j]]
            j += 1
    elif t in ("a", "an") and i + 1 < len(toks) and (toks[i + 1] in UNITS or toks[i + 1] in _SPEED):
        v, j = 1.0, i + 1                               # "a metre"
    elif t in ("a", "an") and i + 1 < len(toks) and toks[i + 1] in ("half", "quarter", "couple"):
        return _number_at(toks, i + 1)
    else:
        return None
    if j + 2 < len(toks) and toks[j] == "and" and toks[j + 1] in ("a", "one") and toks[j + 2] == "half":
        v, j = v + 0.5, j + 3                           # "one and a half"
    return v, j


def quantities(toks: list[str]) -> list[Quantity]:
    """Every number in the tokens with the unit that follows it, if any."""
    out, i = [], 0
    while i < len(toks):
        n = _number_at(toks, i)
        if n is None:
            i += 1
            continue
        v, j = n
        unit = None
        if j < len(toks) and toks[j] in ("more", "further", "extra", "additional") \
                and j + 1 < len(toks) and (toks[j + 1] in UNITS or toks[j + 1] in _SPEED):
            j += 1                                      # "one more metre"
        if j < len(toks) and toks[j] in _SPEED:
            unit, j = "mps", j + 1
        elif j < len(toks) and toks[j] in UNITS:
            unit, f = UNITS[toks[j]]
            v, j = v * f, j + 1
        out.append(Quantity(round(v, 9), unit, i, j))
        i = j
    return out
