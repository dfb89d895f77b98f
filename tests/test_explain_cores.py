"""Why-not and blocking cores: every core is unsatisfiable with the actionable variables
free and every proper subset satisfiable; the enumeration matches brute force over all
subsets on small envelopes."""
from __future__ import annotations

import itertools

import pytest
import z3
from hypothesis import HealthCheck, given, settings, strategies as st

from certexplain import Envelope
from certexplain.errors import QueryError
from certexplain.explain import blocking_cores
from certexplain.loader import load_text
from conftest import COBOT_BASE, CONSTRUCTION_BASE
from z3ref import Fresh


def reachable(env, state, constraints) -> bool:
    """Fresh z3: some in-range setting of the actionable variables makes all of them hold."""
    f = Fresh(env)
    f.add(*[f.holds(c) for c in constraints])
    f.pin(state, [v for v, var in env.spec.variables.items() if not var.actionable])
    return f.check() == z3.sat


def brute_force_cores(env, state, behaviour):
    reqs = [c for c in env.spec.constraints if c in env.spec.behaviours[behaviour].requires]
    unsat = [set(sub) for k in range(1, len(reqs) + 1) for sub in itertools.combinations(reqs, k)
             if not reachable(env, state, sub)]
    return sorted(sorted(u) for u in unsat if not any(o < u for o in unsat))


def test_cobot_why_not(cobot):
    a = cobot.why_not(dict(COBOT_BASE, **{"human.gap": 1.0, "env.tracking": 0.3}), "fast")
    assert sorted(v.id for v in a.violated) == ["tracked", "wide"]
    assert a.blocking_cores == [("tracked",)] and a.fixable is False
    b = cobot.why_not(dict(COBOT_BASE, **{"human.gap": 1.0}), "fast")
    assert b.blocking_cores == [] and b.fixable is True
    assert b.counterfactual["target"] == "fast"
    j = b.to_json()
    for key in ("behaviour", "permitted", "violated", "blocking_cores", "fixable", "text"):
        assert key in j
    assert j["violated"][0]["constraint"] == "wide" and j["violated"][0]["margin"] == pytest.approx(-0.6)


def test_why_not_permitted(cobot):
    a = cobot.why_not(COBOT_BASE, "fast")
    assert a.permitted and a.violated == [] and a.blocking_cores == []


def test_why_not_unknown_behaviour(cobot):
    with pytest.raises(QueryError, match="fast, creep, safe_stop"):
        cobot.why_not(COBOT_BASE, "dance")


def test_paper_why_not_continue_names_the_parameter(construction):
    s = dict(CONSTRUCTION_BASE, **{"env.visibility": 0.52})
    a = construction.why_not(s, "continue")
    assert [v.id for v in a.violated] == ["visibility"]
    assert "P.v_min = 0.6" in a.text and "0.52" in a.text
    assert a.blocking_cores == [("visibility",)] and not a.fixable
    close = dict(CONSTRUCTION_BASE, **{"human.x": 1.0})
    b = construction.why_not(close, "continue")
    assert [v.id for v in b.violated] == ["proximity"] and "P.d_min = 1.5" in b.text and b.fixable


def test_bad_reading_is_a_fail_safe_core(cobot):
    s = dict(COBOT_BASE, **{"human.gap": 1.0})
    s["env.tracking"] = float("nan")
    a = cobot.why_not(s, "fast")
    assert ("tracked",) in a.blocking_cores and a.fixable is False


KNOT = """
[envelope]
id = "knot"
version = "1"
[parameters]
lim = { value = 2.0 }
[state.a]
x = { type = "real", range = [0, 4], actionable = true }
m = { type = "enum", values = ["p", "q", "r"], actionable = true }
[state.e]
z = { type = "real", range = [0, 4] }
b = { type = "bool" }
[constraints.c1]
holds = "a.x >= e.z"
[constraints.c2]
holds = "a.x + e.z <= P.lim + 1"
[constraints.c3]
holds = "a.m == 'p' or e.b"
[constraints.c4]
holds = "a.m != 'p' and a.x <= 1"
[constraints.c5]
holds = "e.z <= 3"
[behaviours]
go = { requires = ["c1", "c2", "c3", "c4", "c5"], fallback = "halt" }
halt = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


@pytest.fixture(scope="module")
def knot():
    return Envelope(load_text(KNOT))


@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.floats(0, 4).map(lambda v: round(v, 1)), st.sampled_from(["p", "q", "r"]),
       st.floats(0, 4).map(lambda v: round(v, 1)), st.booleans())
def test_cores_match_brute_force(knot, x, m, z, b):
    state = {"a.x": x, "a.m": m, "e.z": z, "e.b": b}
    res = blocking_cores(knot, state, "go")
    assert res.complete
    assert sorted(sorted(c) for c in res.cores) == brute_force_cores(knot, state, "go")
    for core in res.cores:
        assert not reachable(knot, state, core)
        for k in range(len(core)):
            assert reachable(knot, state, core[:k] + core[k + 1:])
    assert (res.cores == []) == reachable(knot, state, knot.spec.behaviours["go"].requires)


def construction_states():
    return st.fixed_dictionaries({
        "human.x": st.floats(-3, 3).map(lambda v: round(v, 2)),
        "robot.speed": st.sampled_from([0.1, 0.8]),
        "env.visibility": st.sampled_from([0.2, 0.3, 0.45, 0.7]),
    }).map(lambda d: dict(CONSTRUCTION_BASE, **d))


@settings(max_examples=20, deadline=None, suppress_health_check=list(HealthCheck))
@given(construction_states(), st.sampled_from(["continue", "slow", "manual_follow"]))
def test_construction_cores_minimal_unsat(construction, state, behaviour):
    a = construction.why_not(state, behaviour)
    assert a.cores_complete
    assert sorted(sorted(c) for c in a.blocking_cores) == brute_force_cores(construction, state, behaviour)
    assert a.fixable == (not a.blocking_cores)
