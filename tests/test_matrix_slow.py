"""The feature x command matrix, the slow tier: the same checks as the default tier's matrix
files (tests/test_matrix_*.py), on many more states, runs and questions."""
from __future__ import annotations

import pytest

import test_matrix_commands as C
import test_matrix_explain as E
from matrix import reference as R

pytestmark = pytest.mark.slow
FAMILIES = R.FAMILIES


@pytest.mark.parametrize("name", FAMILIES)
def test_decide_many(name):
    C._decide_states(name, boxes=name != "all", seed=1011, n=3000)


@pytest.mark.parametrize("name", FAMILIES)
def test_decide_batch_many(name):
    C._batch(name, seed=1013, n=20000)


@pytest.mark.parametrize("name", FAMILIES)
def test_step_many(name):
    C._step_runs(name, boxes=name == "uncertainty", seeds=range(1000, 1080), ticks=80,
                 bad_time=0.1 if R.FAMILY[name].time else 0.0)


@pytest.mark.parametrize("name", FAMILIES)
def test_why_and_why_not_many(name):
    env = C.envelope(name)
    f = R.FAMILY[name]
    for s in E.explain_states(name, 1021, 400):
        r = R.decide(f, s)
        assert env.why(s).to_json()["binding"] == r.binding, s
        for b in ("continue", "slow", "pause"):
            assert [v["constraint"] for v in env.why_not(s, b).to_json()["violated"]] == R.violated(f, s, b), (s, b)


@pytest.mark.parametrize("name", ["plain", "collections", "time"])
def test_counterfactual_many(name):
    seen = E._counterfactuals(name, 1023, 150)
    assert seen.get("optimal", 0) >= 5, seen


@pytest.mark.parametrize("name", ["uncertainty", "all"])
def test_counterfactual_robust_many(name):
    seen = E._counterfactuals(name, 1023, 100, robust=True)
    assert seen.get("optimal", 0) + seen.get("feasible", 0) >= 3, seen


@pytest.mark.parametrize("name", FAMILIES)
def test_what_if_many(name):
    for s, changes, a, r in E._what_ifs(name, 1024, 300):
        assert a["behaviour"] == r.behaviour, (s, changes)
