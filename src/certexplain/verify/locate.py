"""Where a `check` finding's subject is declared in the spec text: "FILE:LINE:COL".

Subjects are constraints, behaviours (and `behaviour.requirement`), parameters,
definitions, assumptions and properties. Each may be written as its own table
(`[constraints.proximity]`) or as a key of its section (`proximity = { ... }` under
`[constraints]`); assumptions and properties are the nth `[[...]]` entry, located at their
`id = "..."` line. A subject not found in the text falls back to its section's header,
then to the file's first line, so every finding has a location."""
from __future__ import annotations

import re

# which kind of subject each check reports on (inconclusive findings: see `about`)
SUBJECT = {
    "unsatisfiable_constraint": "constraint", "vacuous_constraint": "constraint",
    "unused_constraint": "constraint",
    "fallback_dangling": "behaviour", "fallback_cycle": "behaviour",
    "terminal_not_always_permitted": "behaviour", "unreachable_behaviour": "behaviour",
    "shadowed_behaviour": "behaviour", "non_monotone_fallback": "behaviour",
    "uncertainty_too_wide": "behaviour",
    "redundant_requirement": "requirement", "parameter_out_of_range": "parameter",
    "assumption_violated": "assumption", "property_violated": "property",
    "unit_mismatch": "expression", "dwell_exceeds_window": "behaviour",
    "never_resumed": "behaviour",
}
SECTION = {"constraint": "constraints", "behaviour": "behaviours", "parameter": "parameters",
           "define": "define", "assumption": "assumptions", "property": "properties"}
_HEADER = re.compile(r"^\s*\[\[?\s*([^\]#]+?)\s*\]\]?\s*(#.*)?$")


class SpecText:
    """The spec's lines, split into tables: (header name, nth occurrence, first line index)."""

    def __init__(self, text: str):
        self.lines = text.splitlines()
        self.tables: list[tuple[str | None, int, int]] = [(None, 0, 0)]
        seen: dict[str, int] = {}
        for i, line in enumerate(self.lines):
            m = _HEADER.match(line)
            if m:
                name = re.sub(r"\s*\.\s*", ".", m.group(1)).replace('"', "").replace("'", "")
                self.tables.append((name, seen.get(name, 0), i))
                seen[name] = seen.get(name, 0) + 1

    def table(self, name: str, nth: int = 0) -> tuple[int, int] | None:
        """(header line index, end index) of the nth table called name."""
        for k, (n, count, start) in enumerate(self.tables):
            if n == name and count == nth:
                end = self.tables[k + 1][2] if k + 1 < len(self.tables) else len(self.lines)
                return start, end
        return None

    def header(self, name: str, nth: int = 0) -> tuple[int, int] | None:
        t = self.table(name, nth)
        if t is None:
            return None
        return t[0] + 1, self.lines[t[0]].index("[") + 1

    def key(self, name: str, key: str, nth: int = 0) -> tuple[int, int] | None:
        """(line, col) of `key =` in the nth table called name (1-based)."""
        t = self.table(name, nth)
        if t is None:
            return None
        pat = re.compile(rf"^(\s*)[\"']?{re.escape(key)}[\"']?\s*=")
        for i in range(t[0] + (name is not None), t[1]):
            m = pat.match(self.lines[i])
            if m:
                return i + 1, len(m.group(1)) + 1

    def word(self, line: int, end: int, needle: str) -> tuple[int, int] | None:
        """The first quoted `needle` from (1-based) line up to (0-based) end."""
        for i in range(line - 1, end):
            for q in ('"', "'"):
                pos = self.lines[i].find(f"{q}{needle}{q}")
                if pos >= 0:
                    return i + 1, pos + 1
        return None


def _declared(text: SpecText, kind: str, name: str, nth: int = 0) -> tuple[int, int] | None:
    section = SECTION[kind]
    if kind in ("assumption", "property"):
        return text.key(section, "id", nth) or text.header(section, nth)
    return text.header(f"{section}.{name}") or text.key(section, name)


def find(spec, kind: str, subject: str, text: SpecText | None = None) -> tuple[int, int] | None:
    """(line, col) where a subject of this kind is declared, or None."""
    text = text or SpecText(spec.source)
    if kind == "requirement":
        b, _, r = subject.partition(".")
        at = _declared(text, "behaviour", b)
        if at is None:
            return None
        t = text.table(f"behaviours.{b}") or text.table("behaviours")
        return text.word(at[0], t[1] if t else at[0], r) or at
    if kind == "expression":                       # as units.py reports: definitions first
        k = next((k for k in ("define", "constraint", "property", "assumption")
                  if _has(spec, k, subject)), None)
        return find(spec, k, subject, text) if k else None
    nth = 0
    if kind == "assumption":
        nth = next((i for i, a in enumerate(spec.assumptions) if a.id == subject), -1)
    elif kind == "property":
        nth = next((i for i, p in enumerate(spec.properties) if p.id == subject), -1)
    if nth < 0:
        return None
    return _declared(text, kind, subject, nth)


def _has(spec, kind: str, name: str) -> bool:
    return {"define": lambda: name in spec.defines,
            "constraint": lambda: name in spec.constraints,
            "property": lambda: any(p.id == name for p in spec.properties),
            "assumption": lambda: any(a.id == name for a in spec.assumptions)}[kind]()


def subject_kind(check: str, details: dict) -> str | None:
    return SUBJECT.get(details.get("about") if check == "inconclusive" else check)


def location(spec, check: str, subject: str, details: dict | None = None,
             text: SpecText | None = None) -> str:
    """"FILE:LINE:COL" of the finding's subject (its section header, else line 1, if not found)."""
    text = text or SpecText(spec.source)
    kind = subject_kind(check, details or {})
    at = find(spec, kind, subject, text) if kind else None
    if at is None and kind in SECTION:
        at = text.header(SECTION[kind])
    line, col = at or (1, 1)
    return f"{spec.file}:{line}:{col}"


def locate_findings(spec, findings) -> None:
    """Set `location` on each finding of a check report."""
    text = SpecText(spec.source)
    for f in findings:
        f.location = location(spec, f.check, f.subject, f.details, text)
