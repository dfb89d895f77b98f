"""Dialogue over recorded decision traces (paper Sec. III): scenarios, simulation, a
deterministic question parser, dialogue memory, role-aware answers and pictures.

Every answer is computed from the trace with the envelope's own controller and
explanation engines; a command is a request that `Envelope.decide` judges."""
from .lexicon import Lexicon, lexicon_of
from .scenario import Scenario, ScenarioError, load_scenario
from .session import Session
from .simulate import simulate
from .timeline import StateTimeline, TraceTimeline
from .understand import INTENTS, Query, understand

__all__ = ["Lexicon", "lexicon_of", "Scenario", "ScenarioError", "load_scenario", "Session",
           "simulate", "StateTimeline", "TraceTimeline", "INTENTS", "Query", "understand"]
