"""Errors of ingest and replay (bad input: the CLI prints them and exits 2)."""
from __future__ import annotations

from ..errors import CertexplainError


class MappingError(CertexplainError):
    """A mapping file that cannot be used; the message names the file and line."""


class BagError(CertexplainError):
    """A bag that cannot be read."""


class ReplayError(CertexplainError):
    """A replay that cannot be answered (a request SPEC lacks, an unreachable scheduler)."""


def need(module: str, extra: str, what: str) -> None:
    """Raise a clear error when an optional dependency is missing."""
    import importlib.util
    if importlib.util.find_spec(module) is None:
        raise CertexplainError(f"{what} needs {module}: pip install 'certexplain[{extra}]'")
