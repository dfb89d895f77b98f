"""What every answer in words must be, whatever the envelope: checked by the golden dialogues
and the property tests."""
from __future__ import annotations

import re

_QUOTED = re.compile(r"\"[^\"]*\"")
_PAREN = re.compile(r"\([^()]*\)")


def sentences(text: str) -> int:
    """Sentences in `text`, not counting what is quoted or in parentheses."""
    t = _QUOTED.sub("Q", text)
    while _PAREN.search(t):
        t = _PAREN.sub("P", t)
    return len(re.findall(r"[.!?](?=\s|$)", t))


def problems(text: str, *, one_sentence: bool = True, statements: tuple[str, ...] = ()) -> list[str]:
    """What is wrong with an answer meant for a worker (empty when nothing is)."""
    out = []
    if not text or not text[0].isupper():
        out.append("does not start with a capital letter")
    if not text or text.rstrip("\"")[-1:] not in (".", "?", "!"):
        out.append("does not end a sentence")
    if "{" in text or "}" in text:
        out.append("a placeholder is left")
    if re.search(r"\b(True|False|None|nan|inf)\b", text):
        out.append("a bare True/False/None/nan/inf")
    if re.search(r"\bI need you (not |never )?to (my|the|both|all|your|its|it|there|nobody|no|each|every|I)\b", text):
        out.append("'I need you to' before a statement")
    for s in statements:
        if re.search(r"I need you (not |never )?to " + re.escape(s), text):
            out.append(f"'I need you to' before the statement {s!r}")
    if re.search(r"\b(chose|have|has) (to )?(chose|went|ran|did)\b|\bhave chose\b|\bdid you \w+ing\b", text):
        out.append("a wrong verb form")
    if re.search(r"\b(did|didn't|can't|can|could) you [a-z]+ing\b", text):
        out.append("a wrong verb form")
    if re.search(r"  | ,|,,|(?<!\.)\.\.(?!\.)|,\.|:\.|\(\)", text):
        out.append("stray spacing or punctuation")
    if re.search(r"\b[a-z]+_[a-z_]+\b|\bP\.[a-z]", text):
        out.append("an id in a worker's answer")
    dup = re.search(r"\b(\w+) \1\b", text)
    if dup and dup.group(1).lower() not in ("that", "had"):
        out.append(f"a doubled word {dup.group(1)!r}")
    if one_sentence and sentences(text) != 1:
        out.append(f"{sentences(text)} sentences, not one")
    return out
