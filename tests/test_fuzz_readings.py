"""Fuzz: hostile readings (NaN, inf, huge integers, wrong types, numpy scalars, missing)
fail safe everywhere: decide and the numpy batch never decide more permissively than the
oracle, and every engine answers or refuses with a CertexplainError, never a traceback."""
from __future__ import annotations

import json
import random

from hypothesis import HealthCheck, given, settings, strategies as st

from certexplain.errors import CertexplainError

from conftest import CONSTRUCTION, CONSTRUCTION_BASE
from fuzzkit.envelopes import HOSTILE_NUMBERS, columns, random_members, random_state
from fuzzkit.oracle import Oracle
from hostile import cli

FUZZ = settings(deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck))
ORACLE = Oracle(CONSTRUCTION.read_text())


def hostile_states(env):
    names = list(env.spec.variables)
    valid = {n: st.sampled_from([None]) for n in names}
    for n, var in env.spec.variables.items():
        k = var.type.kind
        if k in ("real", "int"):
            lo, hi = var.range
            valid[n] = st.floats(lo, hi, allow_nan=False) if k == "real" else st.integers(int(lo), int(hi))
        elif k == "bool":
            valid[n] = st.booleans()
        else:
            valid[n] = st.sampled_from(var.type.values)
    reading = {n: valid[n] | st.sampled_from(HOSTILE_NUMBERS) for n in names}
    for name, coll in env.spec.collections.items():   # members: valid or hostile lists
        reading[name] = st.randoms(use_true_random=False).map(
            lambda r, c=coll: random_members(r, c, hostile=0.5)).filter(lambda m: m != "missing")
    return st.fixed_dictionaries({}, optional=reading)


@settings(FUZZ, max_examples=300)
@given(st.data())
def test_decide_and_batch_fail_safe(construction, data):
    env = construction
    states = [data.draw(hostile_states(env)) for _ in range(3)]
    batch = env.decide_batch(columns(env, states))
    for i, s in enumerate(states):
        d = env.decide(s)
        assert not ORACLE.unsafe(d.behaviour, s), (s, d.behaviour)
        assert not ORACLE.unsafe(str(batch.behaviour[i]), s), (s, batch.behaviour[i])
        assert {e["variable"] for e in d.input_errors if "variable" in e} == ORACLE.bad_readings(s), s
        json.dumps(d.to_json())


@settings(FUZZ, max_examples=40)
@given(st.data())
def test_engines_answer_or_refuse(construction, data):
    env = construction
    s = data.draw(hostile_states(env))
    for ask in (lambda: env.why(s), lambda: env.why_not(s, "manual_follow"),
                lambda: env.what_if(s, ["human.x=1.0"], target="continue", timeout=2),
                lambda: env.counterfactual(s, "manual_follow", metric="l1", timeout=2)):
        try:
            a = ask()
        except CertexplainError:
            continue
        json.dumps(a.to_json(), default=str)


def test_hostile_state_files_through_the_cli(tmp_path, construction):
    rng = random.Random(15)
    literals = ["NaN", "Infinity", "-Infinity", "1e999", "9" * 500, "-" + "9" * 5000, "[]", "{}", '"x"',
                "true", "null", "[" * 5000 + "]" * 5000, '{"a": {"b": 1}}', "0.1e-400", "-0"]
    for i, lit in enumerate(literals):
        s = dict(random_state(rng, construction.spec, hostile=0.0), **{"env.visibility": "@@"})
        text = json.dumps(s).replace('"@@"', lit)
        p = tmp_path / f"s{i}.json"
        p.write_text(text)
        r = cli("decide", CONSTRUCTION, "--state", p, "--json")
        assert r.rc in (0, 2) and not r.traceback, (lit, r.err)
        if r.rc == 0:
            state = json.loads(text, parse_int=lambda t: int(t) if len(t) < 4000 else float("inf"))
            assert not ORACLE.unsafe(r.json()["behaviour"], state), (lit, r.out)
            assert "env.visibility" in {e.get("variable") for e in r.json()["input_errors"]} or lit in ("-0", "0.1e-400")


def test_the_oracle_reads_members(construction):
    """The oracle's own reading of collections (not the runtime's): a worker 1 m from the
    robot blocks everything but stop, none or one far away blocks nothing, and a bad
    member list or field is a bad reading that blocks what reads it."""
    base = {"robot.x": 0.0, "robot.y": 0.0}
    near, far = {"id": "w2", "x": 1.0, "y": 0.0}, {"x": 9.0, "y": 0.0}
    assert ORACLE.holds("crew_proximity", dict(base, crew=[near])) is False
    assert ORACLE.holds("crew_proximity", dict(base, crew=[far])) is True
    assert ORACLE.holds("crew_proximity", base) is True                 # absent = empty
    assert ORACLE.holds("crew_proximity", dict(base, crew=[far, far])) is False   # max = 1
    bad = dict(base, crew=[{"x": float("nan"), "y": 0.0}])
    assert ORACLE.holds("crew_proximity", bad) is False
    assert "crew[0].x" in ORACLE.bad_readings(bad)
    fork = dict(base, **{"human.x": 0.0, "human.y": 0.0}, forklifts=[{"x": 1.0, "y": 0.0, "moving": True}])
    assert ORACLE.holds("fork_room", fork) is False
    assert ORACLE.holds("fork_room", dict(fork, forklifts=[{"x": 1.0, "y": 0.0, "moving": False}])) is True
    assert ORACLE.claim("any(w.separation < P.d_min for w in crew)", dict(base, crew=[near]), "stop", "continue")
    clear = dict(CONSTRUCTION_BASE)
    assert construction.decide(dict(clear, crew=[far])).behaviour == "continue"
    for crew in ([near], bad["crew"]):
        assert construction.decide(dict(clear, crew=crew)).behaviour == "stop"
