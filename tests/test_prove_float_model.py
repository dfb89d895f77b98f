"""Proof obligations are written in the float model of the runtime (backends/smtlib.py):
every float64 execution must be one of the model's behaviours, and a constraint that holds
only through rounding is caught, not 'proved' away."""
from __future__ import annotations

import math
import random

import z3

from certexplain import Envelope
from certexplain.backends.smtlib import Script
from certexplain.ir import cmp, conj, const, neg_bool
from certexplain.ir.passes import Lowering
from certexplain.ir.passes.temporal import uses_time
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


def test_every_float_execution_is_a_behaviour_of_the_model():
    """Pin random (and boundary) states, with members; the runtime's verdict on every
    constraint must be consistent with the float model of the state's instance (sat), while
    contradicting it must not be forced."""
    import certexplain
    from certexplain.members import instance, slot_state
    from conftest import CONSTRUCTION
    construction = certexplain.load(CONSTRUCTION)        # fresh: no engine state of others
    rng = random.Random(3)

    def near(s, r):
        a = rng.uniform(0, 2 * math.pi)
        return s["robot.x"] + r * math.cos(a), s["robot.y"] + r * math.sin(a)

    for i in range(25):
        s = dict(CONSTRUCTION_BASE)
        s["robot.x"], s["robot.y"] = rng.uniform(-20, 20), rng.uniform(-20, 20)
        r = rng.choice([1.5, 1.0, 0.5]) if i % 2 else rng.uniform(0, 5)
        s["human.x"], s["human.y"] = near(s, r)
        s["human.side"] = rng.choice(["left", "right"])
        s["crew"] = [dict(zip("xy", near(s, rng.choice([1.5, rng.uniform(0, 4)]))))
                     for _ in range(rng.randint(0, 1))]
        s["forklifts"] = [dict(zip("xy", near(s, rng.uniform(0, 6))), moving=rng.random() < 0.5)
                          for _ in range(rng.randint(0, 2))]
        margins = construction.margins(s)
        inst = instance(construction, s)
        spec = inst.spec
        low = Lowering(spec, "float")
        verdicts = [low.holds(c) if m >= 0 else neg_bool(low.holds(c)) for c, m in margins.items()
                    if not uses_time(spec.constraints[c].holds)]    # a tick's own readings
        pins = [cmp("eq", low.var(k), const(v, spec.variables[k].type))
                for k, v in slot_state(inst, s).items()]
        sc = Script(spec)
        sc.add(low.lower(conj(pins + verdicts)))
        text = sc.text()
        solver = z3.SolverFor("QF_NRA")      # nlsat: every reading is pinned
        solver.set("timeout", 60000)          # a hang is a failure here, not a stuck suite
        solver.from_string(text)
        assert solver.check() == z3.sat, (s, margins)


def test_iso15066_prefix_claim_proved_and_a_false_one_refuted():
    """Monotone rounding is what proves 'inside the human's share of the protective distance
    means stop' (a float64 sum of non-negative terms is no smaller than its prefix); a claim
    that is false (reduced speed keeps the full-speed distance) is refuted, with a
    counterexample the runtime confirms, on every run."""
    from pathlib import Path
    path = Path(__file__).resolve().parent.parent / "specs" / "ssm_iso15066.toml"
    text = path.read_text() + """
[[properties]]
id = "reduced-keeps-the-full-speed-distance"
claim = "implies(decision == 'reduced_speed', separation >= protective)"
"""
    env = Envelope(load_text(text, "ssm.toml"))
    obs = {o["id"]: o for o in prove(env, timeout_ms=10000).to_json()["obligations"]}
    assert obs["inside-the-human-margin-means-stop"]["status"] == "proved"
    bad = obs["reduced-keeps-the-full-speed-distance"]
    assert bad["status"] == "refuted", bad
    cx = bad["counterexample"]
    d = env.decide(cx["state"])
    assert d.behaviour == "reduced_speed"
