"""Errors users see: every one names where the problem is."""
from __future__ import annotations


class CertexplainError(Exception):
    """Base of the errors certexplain raises on bad input (CLI exit 2)."""


class SpecError(CertexplainError):
    """An envelope spec that cannot be loaded: names file, location, subexpression."""

    def __init__(self, message: str, *, file: str | None = None, where: str | None = None,
                 line: int | None = None, col: int | None = None, expr: str | None = None):
        self.message, self.file, self.where = message, file, where
        self.line, self.col, self.expr = line, col, expr
        super().__init__(self.render())

    def render(self) -> str:
        loc = self.file or "<spec>"
        if self.line is not None:
            loc += f":{self.line}"
            if self.col is not None:
                loc += f":{self.col}"
        parts = [loc]
        if self.where:
            parts.append(self.where)
        text = ": ".join(parts) + ": " + self.message
        if self.expr:
            text += f"\n    in: {self.expr}"
        return text


class StateError(CertexplainError):
    """A state that is not a state at all (not an object, or keys naming no variable)."""


class QueryError(CertexplainError):
    """A question about a behaviour, variable or parameter the envelope does not have."""
