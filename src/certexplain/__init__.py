"""certexplain: robot safety envelopes that explain themselves, and prove it.

`load`, `Envelope`, `Decision` and `BatchDecision` are loaded on first use (PEP 562), so
that importing a lower layer (`certexplain.ir`) does not pull in the controller."""
from importlib import import_module

from .errors import CertexplainError, QueryError, SpecError, StateError

__version__ = "0.1.0"
__all__ = ["load", "Envelope", "Decision", "BatchDecision", "SpecError", "StateError",
           "QueryError", "CertexplainError", "__version__"]

_LAZY = {"load": "envelope", "Envelope": "envelope", "Decision": "decision",
         "BatchDecision": "decision"}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
