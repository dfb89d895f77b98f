"""Issue 21: `export` of a spec with time exports the tick relation (memory cells as declared
inputs, the next memory as defined outputs) and says so; z3 reads it, and a (state, memory)
pair decides there - decision and next memory - as `env.controller().step` does."""
from __future__ import annotations

import json
import math
import random

import pytest
import z3

import certexplain
from certexplain.backends.smtlib import rational
from certexplain.cli import main
from certexplain.verify.export import smtlib
from conftest import CONSTRUCTION, CONSTRUCTION_BASE, ENVELOPES

DWELL = ENVELOPES / "dwell.toml"
RLIMIT = 50_000_000


def _literal(t, value):
    if t.kind == "enum":
        return f"|{t.name}!{t.values.index(value)}|"
    if t.kind == "bool":
        return "true" if value else "false"
    return rational(value)


def _check(text: str) -> str:
    s = z3.Solver()
    s.set("rlimit", RLIMIT)
    s.from_string(text)
    return str(s.check())


def _pins(env, readings: dict, t: float, memory: dict, cand: str) -> str:
    model = env.temporal
    out = []
    for name, v in readings.items():
        var = model.spec.variables[name]
        if isinstance(v, float) and not math.isfinite(v):
            out.append(f"(assert (not |ok:{name}|))")         # unusable: the value is free
        else:
            out.append(f"(assert |ok:{name}|) (assert (= |{name}| {_literal(var.type, v)}))")
    out.append(f"(assert |ok:t|) (assert (= |t| {rational(t)}))")
    for c in model.cells:
        out.append(f"(assert (= |memory.{c.name}| {_literal(c.type, memory[c.name])}))")
    out.append(f"(assert (= |candidate| |behaviour!{env.behaviours.index(cand)}|))")
    return " ".join(out)


def _agrees(env, text, readings, t, before, d, after, extra=""):
    pins = _pins(env, readings, t, before, d.candidate) + extra
    b = env.behaviours.index(d.behaviour)
    q = text + f"(assert |domain|) {pins} (assert (not (= |decision| |behaviour!{b}|)))\n(check-sat)\n"
    assert _check(q) == "unsat", ("decision", readings, t, d.behaviour)
    cells = env.temporal.cells
    same = " ".join(f"(= |next.{c.name}| {_literal(c.type, after[c.name])})" for c in cells)
    q = text + f"(assert |domain|) {pins} (assert (not (and {same})))\n(check-sat)\n"
    assert _check(q) == "unsat", ("next memory", readings, t, after)
    q = text + f"(assert |domain|) {pins}\n(check-sat)\n"
    assert _check(q) == "sat"                     # the pins are consistent: not vacuous


def test_dwell_export_is_the_tick_relation_and_steps_as_the_controller():
    env = certexplain.load(DWELL)
    text = smtlib(env)
    assert "tick relation" in text.splitlines()[2] and "memory" in text.splitlines()[2]
    for c in env.temporal.cells:
        assert f"(declare-const |memory.{c.name}|" in text
        assert f"(define-fun |next.{c.name}| ()" in text
    rng = random.Random(21)
    ctl = env.controller()
    t = 0.0
    for i in range(14):
        readings = {"env.camera_conf": rng.choice([0.3, 0.62, 0.9, 0.95]),
                    "env.obstacle": rng.random() < 0.2,
                    "robot.load": round(rng.uniform(0, 20), 2)}
        if i == 9:
            readings["env.camera_conf"] = float("nan")        # a bad reading: fail-safe
        before = ctl.memory
        d = ctl.step({**readings, "t": t})
        _agrees(env, text, readings, t, before, d, ctl.memory)
        t = round(t + rng.choice([0.05, 0.1, 0.2, 0.25]), 3)


def test_initial_pins_a_first_tick():
    """With |initial| the exported tick is the first tick `decide` judges on one state."""
    env = certexplain.load(DWELL)
    text = smtlib(env)
    s = {"env.camera_conf": 0.9, "env.obstacle": False, "robot.load": 3.0}
    want = env.decide(s).behaviour                          # held_for is false at a first tick
    assert want == "reduced"
    pins = " ".join(f"(assert |ok:{k}|) (assert (= |{k}| {_literal(env.temporal.spec.variables[k].type, v)}))"
                    for k, v in s.items())
    q = (text + f"(assert |domain|) (assert |initial|) {pins} (assert |ok:t|) (assert (= |t| 0.0)) "
         f"(assert (= |candidate| |behaviour!0|)) (assert (not (= |decision| |behaviour!"
         f"{env.behaviours.index(want)}|)))\n(check-sat)\n")
    assert _check(q) == "unsat"


def test_construction_export_with_members_steps_as_the_controller():
    env = certexplain.load(CONSTRUCTION)
    text = smtlib(env)
    ctl = env.controller()
    rng = random.Random(3)
    for i in range(6):
        readings = dict(CONSTRUCTION_BASE, **{"human.x": round(rng.uniform(-3, 3), 2),
                                              "env.visibility": rng.choice([0.3, 0.5, 0.7, 0.9])})
        before = ctl.memory
        d = ctl.step({**readings, "t": 0.5 * i})
        counts = "".join(f" (assert (= |{c}.count| 0))" for c in env.spec.collections)
        _agrees(env, text, readings, 0.5 * i, before, d, ctl.memory, counts)


def test_export_command_says_it_exports_the_tick(capsys):
    assert main(["export", str(DWELL), "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    env = certexplain.load(DWELL)
    assert j["semantics"] == "tick" and "tick relation" in j["note"]
    assert j["memory"] == [f"memory.{c}" for c in env.temporal.cell_names]
    assert j["next"] == [f"next.{c}" for c in env.temporal.cell_names]
    assert main(["export", str(DWELL)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("; certexplain export") and "tick relation" in err
    assert main(["export", str(ENVELOPES / "palletiser.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["semantics"] == "state"
