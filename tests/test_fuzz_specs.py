"""Fuzz: random envelopes and mutants of the shipped specs. A spec loads or is refused with
a SpecError; a loaded one never decides more permissively than the independent oracle
(runtime and numpy batch alike), and `check` / `prove` never claim what the runtime
contradicts. Derandomised: CI replays the same inputs; benchmarks/fuzz.py explores."""
from __future__ import annotations

import random
import warnings

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from certexplain import Envelope
from certexplain.errors import SpecError
from certexplain.loader import load_text

from conftest import CONSTRUCTION, SPECS
from fuzzkit.bombs import OVERFLOW_ITE
from fuzzkit.envelopes import columns, envelopes, mutate, random_state, readings
from fuzzkit.oracle import Oracle

FUZZ = settings(deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck))


def loaded(text: str):
    try:
        return Envelope(load_text(text, "fuzz.toml"))
    except SpecError:
        return None


def unsafe_decisions(env, oracle, states):
    """States where the runtime or the batch decides a behaviour the oracle proves blocked."""
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        batch = env.decide_batch(columns(env, states))
    for i, s in enumerate(states):
        d = env.decide(s)
        if oracle.unsafe(d.behaviour, s):
            out.append(("runtime", s, d.behaviour))
        if oracle.unsafe(str(batch.behaviour[i]), s):
            out.append(("batch", s, str(batch.behaviour[i])))
    return out


@settings(FUZZ, max_examples=150)
@given(envelopes(), st.lists(readings(), min_size=4, max_size=4))
def test_random_envelopes_are_never_more_permissive_than_the_oracle(e, states):
    env = loaded(e.text)
    assert env is not None, e.text                  # the generator writes valid specs
    assert unsafe_decisions(env, Oracle(e.text), states) == []


@pytest.mark.parametrize("base", ["construction.toml", "paper_table2.toml"])
def test_mutants_load_or_fail_cleanly_and_decide_safely(base):
    text = (SPECS / base).read_text()
    rng = random.Random(15)
    tried = refused = 0
    for _ in range(150):
        m = mutate(text, rng, n=rng.randint(1, 3))
        tried += 1
        try:
            env = Envelope(load_text(m, "m.toml"))
        except SpecError as e:
            assert str(e).startswith("m.toml"), e             # names the file
            refused += 1
            continue
        try:
            oracle = Oracle(m)
        except Exception:                                    # noqa: BLE001 (the oracle's TOML reading only)
            continue
        states = [random_state(rng, env.spec) for _ in range(8)]
        assert unsafe_decisions(env, oracle, states) == [], m
    assert 0 < refused < tried


def _claims_contradicted(env, text, rng, n=60):
    """(finding or obligation, state) pairs that `check` / `prove` claim and the runtime refutes."""
    from certexplain.verify.check import check
    from certexplain.verify.prove import prove
    oracle = Oracle(text)
    states = [random_state(rng, env.spec, hostile=0.0) for _ in range(n)]
    out = []
    report = check(env, timeout_ms=2000)
    for f in report.findings:
        for s in states:
            d = env.decide(s)
            m = d.margins.get(f.subject)
            if f.check == "unsatisfiable_constraint" and m is not None and m > 1e-6 and oracle.holds(f.subject, s):
                out.append((f.check, f.subject, s))
            if f.check == "vacuous_constraint" and m is not None and m < -1e-6 and oracle.holds(f.subject, s) is False:
                out.append((f.check, f.subject, s))
            if f.check == "unreachable_behaviour" and d.behaviour == f.subject:
                out.append((f.check, f.subject, s))
    proved = prove(env, timeout_ms=2000)
    claims = {p.id: p.text for p in env.spec.properties}
    for ob in proved.outcomes:
        oid = ob.obligation.id
        if ob.status != "proved" or oid not in claims:
            continue
        for s in states:
            d = env.decide(s)
            if oracle.claim(claims[oid], s, d.behaviour, d.candidate) is False:
                out.append(("proved", oid, s))
    return out


@settings(FUZZ, max_examples=30)
@given(envelopes(max_constraints=3, depth=2), st.integers(0, 2**32))
def test_check_and_prove_claim_nothing_the_runtime_contradicts(e, seed):
    env = loaded(e.text)
    assert env is not None
    assert _claims_contradicted(env, e.text, random.Random(seed)) == []


def test_the_oracle_is_not_the_runtime():
    """The oracle disagrees with the runtime where the runtime is wrong (issue 15 item 2):
    evidence that it is an independent check, not a copy."""
    o = Oracle(OVERFLOW_ITE)
    assert o.unsafe("go", {"h.x": 1.0, "h.y": 0.0})
    assert not o.unsafe("go", {"h.x": 0.0, "h.y": 0.0}) or o.permitted("go", {"h.x": 0.0, "h.y": 0.0}) is False


def test_overflow_through_a_conditional_fails_safe():
    env = Envelope(load_text(OVERFLOW_ITE))
    o = Oracle(OVERFLOW_ITE)
    states = [{"h.x": x, "h.y": 0.0} for x in (1.0, -3.5, 1e-3, 10.0)]
    assert unsafe_decisions(env, o, states) == []


def test_overflow_through_a_conditional_is_not_proved():
    env = Envelope(load_text(OVERFLOW_ITE))
    assert _claims_contradicted(env, OVERFLOW_ITE, random.Random(2), n=20) == []


NO_LINE = {
    "unterminated string at the end": (CONSTRUCTION.read_text() + '\n[[properties]]\nid = "x"\nclaim = "oops'),
    "no behaviours": CONSTRUCTION.read_text().split("[behaviours]")[0],
}


@pytest.mark.parametrize("name", NO_LINE)
def test_spec_errors_name_a_line(name):
    with pytest.raises(SpecError) as e:
        load_text(NO_LINE[name], "m.toml")
    assert e.value.line is not None, str(e.value)
