"""`certexplain export --format smtlib`: z3 and cvc5 both read the text, and its definitions
decide as the controller does."""
from __future__ import annotations

import random

import pytest

import certexplain
from certexplain.backends.smtlib import rational
from certexplain.cli import main
from certexplain.verify.export import smtlib
from certexplain.verify.solvers import run

from conftest import CONSTRUCTION, CONSTRUCTION_BASE, SPECS


def _literal(env, name, value):
    t = env.spec.variables[name].type
    if t.kind == "enum":
        return f"|{t.name}!{t.values.index(value)}|"
    if t.kind == "bool":
        return "true" if value else "false"
    return rational(value)


@pytest.mark.parametrize("float_model", [False, True])
def test_both_solvers_read_the_export_and_it_decides_as_the_controller(float_model):
    env = certexplain.load(CONSTRUCTION)
    text = smtlib(env, float_model=float_model)
    rng = random.Random(5)
    for _ in range(6):
        s = dict(CONSTRUCTION_BASE, **{"human.x": round(rng.uniform(-3, 3), 2),
                                       "human.y": round(rng.uniform(-3, 3), 2),
                                       "human.side": rng.choice(["left", "right"]),
                                       "human.guiding": rng.random() < 0.5,
                                       "env.visibility": round(rng.uniform(0, 1), 2)})
        for cand in ("continue", "manual_follow"):
            want = env.decide(s, request=cand).behaviour
            b = env.behaviours.index(want)
            pins = " ".join(f"(assert (= |{k}| {_literal(env, k, v)}))" for k, v in s.items())
            pins += "".join(f" (assert (= |{c}.count| 0))" for c in env.spec.collections)  # none listed
            # a spec with time exports its tick relation: a single state is its first tick
            pins += " (assert |initial|) (assert |ok:t|) (assert (= |t| 0.0))"
            pins += "".join(f" (assert |ok:{k}|)" for k in s)
            q = (text + f"(assert |domain|) {pins} (assert (= |candidate| |behaviour!"
                 f"{env.behaviours.index(cand)}|)) (assert (not (= |decision| |behaviour!{b}|)))\n(check-sat)\n")
            answers = {k: r.result for k, r in run(("z3", "cvc5"), q, 10000).items()}
            assert answers == {"z3": "unsat", "cvc5": "unsat"}, (s, cand, answers)


@pytest.mark.parametrize("name", ["construction.toml", "ssm_iso15066.toml", "palletizing.toml"])
def test_every_constraint_and_behaviour_is_named(name, capsys):
    env = certexplain.load(SPECS / name)
    assert main(["export", str(SPECS / name), "--format", "smtlib"]) == 0
    text = capsys.readouterr().out
    for c in env.spec.constraints:
        assert f"(define-fun |holds.{c}| () Bool" in text
    for b in env.behaviours:
        assert f"(define-fun |permitted.{b}| () Bool" in text
        assert f"(define-fun |decision_of.{b}| ()" in text
    assert "(check-sat)" not in text
