"""Errors users see: every one names where the problem is."""
from __future__ import annotations


class CertexplainError(Exception):
    """Base of the errors certexplain raises on bad input (CLI exit 2).

    `location` ("FILE", "FILE:LINE" or "FILE:LINE:COL") is set where the raiser knows it;
    otherwise the command line reads it from a leading "FILE:LINE: " of the message."""
    location: str | None = None


class SpecError(CertexplainError):
    """An envelope spec that cannot be loaded: names file, location, subexpression."""

    def __init__(self, message: str, *, file: str | None = None, where: str | None = None,
                 line: int | None = None, col: int | None = None, expr: str | None = None):
        self.message, self.file, self.where = message, file, where
        self.line, self.col, self.expr = line, col, expr
        super().__init__(self.render())

    @property
    def location(self) -> str | None:
        return None if self.file is None else self._at(self.file)

    def _at(self, file: str) -> str:
        if self.line is None:
            return file
        return f"{file}:{self.line}" + (f":{self.col}" if self.col is not None else "")

    def render(self) -> str:
        loc = self._at(self.file or "<spec>")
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


class UsageError(CertexplainError):
    """A command line that does not parse (unknown option, missing argument)."""

    def __init__(self, message: str, usage: str = ""):
        super().__init__(message)
        self.usage = usage
