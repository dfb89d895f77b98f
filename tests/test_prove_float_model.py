"""Proof obligations are written in the float model of the runtime (backends/smtlib.py):
every float64 execution must be one of the model's behaviours, and a constraint that holds
only through rounding is caught, not 'proved' away."""
from __future__ import annotations

import math
import random

import z3

from certexplain import Envelope
from certexplain.backends.smtlib import SmtLibWriter, script
from certexplain.loader import load_text
from certexplain.verify.prove import prove

from conftest import CONSTRUCTION_BASE

EPS = """
[envelope]
id = "eps"
version = "1"
[state.human]
x = { type = "real", range = [1, 5] }
[constraints.c]
holds = "human.x + 1e-20 <= human.x"
[behaviours]
go = { requires = ["c"], fallback = "stop" }
stop = { terminal = true }
[policy]
nominal = "go"
[[properties]]
id = "never-go"
claim = "decision != 'go'"
"""


def test_rounding_only_constraint_is_refuted_with_a_runtime_counterexample():
    env = Envelope(load_text(EPS, "eps.toml"))
    assert env.decide({"human.x": 2.0}).behaviour == "go"      # float64: 2.0 + 1e-20 == 2.0
    ob = {o["id"]: o for o in prove(env).to_json()["obligations"]}["never-go"]
    assert ob["status"] == "refuted" and ob["counterexample"] is not None


def _pin(w: SmtLibWriter, name: str, value, spec) -> str:
    var = spec.variables[name]
    if var.type.kind == "enum":
        return f"(= |{name}| |{var.type.name}:{value}|)"
    if var.type.kind == "bool":
        return f"(= |{name}| {'true' if value else 'false'})"
    from certexplain.backends.smtlib import rational
    return f"(= |{name}| {rational(value)})"


def test_every_float_execution_is_a_behaviour_of_the_model(construction):
    """Pin random (and boundary) states; the runtime's verdict on every constraint must be
    consistent with the float model (sat), while contradicting it must not be forced."""
    rng = random.Random(3)
    spec = construction.spec
    for i in range(25):
        s = dict(CONSTRUCTION_BASE)
        s["robot.x"], s["robot.y"] = rng.uniform(-20, 20), rng.uniform(-20, 20)
        r = rng.choice([1.5, 1.0, 0.5]) if i % 2 else rng.uniform(0, 5)
        a = rng.uniform(0, 2 * math.pi)
        s["human.x"], s["human.y"] = s["robot.x"] + r * math.cos(a), s["robot.y"] + r * math.sin(a)
        s["human.side"] = rng.choice(["left", "right"])
        margins = construction.margins(s)
        w = SmtLibWriter(spec, float_model=True)
        verdicts = [w.holds(c) if m >= 0 else f"(not {w.holds(c)})" for c, m in margins.items()]
        text = script(w, [_pin(w, k, v, spec) for k, v in s.items()] + verdicts)
        solver = z3.Solver()
        solver.from_string(text)
        assert solver.check() == z3.sat, (s, margins)
