"""C identifiers of an envelope's names (docs/native.md, Names)."""
from __future__ import annotations

import re

from ..errors import CertexplainError

_BAD = re.compile(r"[^A-Za-z0-9_]")
_C_KEYWORDS = frozenset("""auto break case char const continue default do double else enum extern
float for goto if inline int long register restrict return short signed sizeof static struct
switch typedef union unsigned void volatile while _Bool _Complex _Imaginary""".split())


def ident(name: str) -> str:
    """A name as a C identifier: characters outside [A-Za-z0-9_] -> `_`, `e_` before a digit."""
    s = _BAD.sub("_", name)
    if not s or s[0].isdigit():
        s = "e_" + s
    if s in _C_KEYWORDS:
        s += "_"
    return s


def envelope_name(spec_id: str) -> str:
    """`<name>`: the envelope id as a lower-case C identifier."""
    return ident(spec_id.lower())


def distinct(names: dict[str, str], what: str) -> dict[str, str]:
    """names (original -> C identifier), refused when two map to one identifier."""
    seen: dict[str, str] = {}
    for orig, c in names.items():
        if c in seen:
            raise CertexplainError(f"{what} {seen[c]!r} and {orig!r} are both {c!r} in C: rename one")
        seen[c] = orig
    return names


__all__ = ["ident", "envelope_name", "distinct"]
