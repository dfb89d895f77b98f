"""Explanations computed from the same compiled constraints that chose the behaviour:
Why (causal), Why-not (contrastive), What-if and certified counterfactuals."""
from .answers import (Alternative, ConstraintFact, CounterfactualAnswer, WhatIfAnswer,
                      WhyAnswer, WhyNotAnswer)
from .cores import Cores, blocking_cores
from .counterfactual import METRICS, counterfactual
from .sufficient import SufficientReason, sufficient_reason
from .what_if import parse_assignment, what_if
from .why import why
from .why_not import why_not

__all__ = ["why", "why_not", "what_if", "counterfactual", "blocking_cores", "sufficient_reason",
           "parse_assignment", "METRICS", "WhyAnswer", "WhyNotAnswer", "WhatIfAnswer",
           "CounterfactualAnswer", "Alternative", "ConstraintFact", "Cores", "SufficientReason"]
