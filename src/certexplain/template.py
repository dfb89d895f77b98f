"""`says` templates: "keep {P.d_min} m between us (now {separation:.1f} m)".

Placeholders name a variable, a parameter (P.name) or a definition, with an optional
format spec. They are looked up, never evaluated."""
from __future__ import annotations

import re

_FIELD = re.compile(r"\{([^{}:!]*)(?::([^{}]*))?\}")
MAX_WIDTH = 100              # width / precision of a format spec: more is a memory bomb


def placeholders(template: str) -> list[tuple[str, str]]:
    """(name, format spec) for each placeholder; ValueError on a malformed one."""
    stripped = template.replace("{{", "").replace("}}", "")
    out = []
    for m in _FIELD.finditer(stripped):
        name = m.group(1).strip()
        if not name:
            raise ValueError("empty placeholder {}")
        fmt = m.group(2) or ""
        if any(int(d) > MAX_WIDTH for d in re.findall(r"\d+", fmt)):
            raise ValueError(f"format {{{m.group(0)[1:-1]}}} asks for more than {MAX_WIDTH} "
                             "characters")
        try:
            format(1.0, fmt)
        except ValueError:
            raise ValueError(f"bad format spec {fmt!r} in {{{m.group(0)[1:-1]}}}") from None
        out.append((name, fmt))
    rest = _FIELD.sub("", stripped)
    if "{" in rest or "}" in rest:
        raise ValueError("unbalanced { or } (write {{ and }} for literal braces)")
    return out


def render(template: str, values: dict[str, object]) -> str:
    """Fill placeholders from values; a missing value prints as '?' (e.g. a bad reading)."""
    def sub(m: re.Match) -> str:
        name, fmt = m.group(1).strip(), m.group(2) or ""
        v = values.get(name)
        if v is None:
            return "?"
        try:
            return format(v, fmt)
        except (ValueError, TypeError, OverflowError):    # a bad reading: shown, never raised
            from .state import show
            return show(v)
    parts = template.split("{{")
    out = []
    for p in parts:
        out.append("}".join(_FIELD.sub(sub, q) for q in p.split("}}")))
    return "{".join(out)
