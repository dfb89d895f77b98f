"""certexplain: robot safety envelopes that explain themselves, and prove it."""
from .errors import CertexplainError, QueryError, SpecError, StateError
from .envelope import Envelope, load
from .decision import Decision, BatchDecision

__version__ = "0.1.0"
__all__ = ["load", "Envelope", "Decision", "BatchDecision", "SpecError", "StateError",
           "QueryError", "CertexplainError", "__version__"]
