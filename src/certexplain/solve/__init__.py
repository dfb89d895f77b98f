"""The solver layer: one Encoding (z3 terms of the lowered IR) per envelope and mode, and
one Session per question (assumption literals, cores, MUS enumeration, model decoding,
deadlines). explain/ and verify/ talk to z3 only through here."""
from .deadline import Deadline
from .encoding import Encoding, Term
from .session import SAT, UNKNOWN, UNSAT, Session, answer

__all__ = ["Deadline", "Encoding", "Term", "Session", "SAT", "UNSAT", "UNKNOWN", "answer"]
