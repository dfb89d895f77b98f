"""Dialogue over recorded decision traces (paper Sec. III): scenarios, simulation, a
deterministic question parser, dialogue memory, role-aware answers and pictures.

Every answer is computed from the trace with the envelope's own controller and
explanation engines; a command is a request that `Envelope.decide` judges."""
from .lexicon import Lexicon, lexicon_of

from .session import Session

from .understand import Query, understand

__all__ = ["Lexicon", "lexicon_of", "Session", 
           "Query", "understand"]
