"""Verification engines: `check` (consistency findings), `units` (unit inference), `prove`
(obligations discharged by z3 and cvc5 from SMT-LIB text) and `certificate` (proofs/)."""
from .check import CheckReport, Finding, check
from .prove import ProveReport, obligations, prove

__all__ = ["check", "CheckReport", "Finding", "prove", "ProveReport", "obligations"]
