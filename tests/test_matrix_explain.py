"""The feature x command matrix, explanations: why, why-not, counterfactual and what-if on
each family of tests/matrix/, every answer checked against the family's hand-written
reference controller (a counterfactual's state is re-decided by the reference; `infeasible`
only where a grid search of the actionable variables finds no state)."""
from __future__ import annotations

import math
import random

import pytest

from matrix import gen
from matrix import reference as R
from matrix.harness import cli, envelope, reachable, write_state

FAMILIES = R.FAMILIES


def fam(name: str) -> R.Family:
    return R.FAMILY[name]


def explain_states(name: str, seed: int, n: int, bad: float = 0.1) -> list[dict]:
    """States for the explanations: exact point readings where uncertainty is declared
    together with time (a box inside held_for is a known defect of its own: see the commands file)."""
    return gen.states(fam(name), seed, n, bad=bad, boxes=name != "all")


def crew_list_ok(s: dict) -> bool:
    return len(s.get("crew", [])) <= R.MAX_CREW


@pytest.mark.parametrize("name", FAMILIES)
def test_why(name):
    env = envelope(name)
    for i, s in enumerate(explain_states(name, 21, 40)):
        r = R.decide(fam(name), s)
        a = env.why(s).to_json()
        assert (a["behaviour"], a["binding"], a["active"]) == (r.behaviour, r.binding, r.active), (i, s)


@pytest.mark.parametrize("name", FAMILIES)
def test_why_not(name):
    env = envelope(name)
    for i, s in enumerate(explain_states(name, 22, 30)):
        for b in ("continue", "slow"):
            a = env.why_not(s, b).to_json()
            assert [v["constraint"] for v in a["violated"]] == R.violated(fam(name), s, b), (i, s, b)
            assert a["permitted"] == R.permits(fam(name), s, b)


def _after_wait(f: R.Family, a: dict, target: str, exact: bool) -> bool:
    """A change plus a wait (docs/explain.md, "Over time"): the reference controller, run
    from a first tick with the changed readings held still, at ticks dt apart, permits the
    target at `resume_at`."""
    wait, resume = a["wait"], a["resume_at"]
    n = max(1, math.ceil(wait / R.DT[1] - 1e-9))
    times = [wait * i / n for i in range(n)] + [resume]
    ds = R.run(f, [dict(a["state"], t=t) for t in times], exact=exact)
    return all(ds[-1].status[c] == "holds" for c in f.requires[target])


@pytest.mark.parametrize("name", ["collections", "all"])
def test_why_and_why_not_name_the_members(name):
    """The members that violate crew_clear (the reference's), by id, in why-not's `members`
    and in the words of its `says` (docs/collections.md: `{w}` is the binding member)."""
    env = envelope(name)
    asked = 0
    for s in explain_states(name, 26, 200, bad=0.0):
        close = R.too_close(s)
        if not close or not crew_list_ok(s):
            continue
        a = env.why_not(s, "continue").to_json()
        assert a["members"].get("crew_clear") == close, (s, a["members"])
        words = next(v["says"] for v in a["violated"] if v["constraint"] == "crew_clear")
        assert "?" not in words and any(f"({c} is " in words for c in close), (s, words)
        asked += 1
    assert asked >= 5


def _check_counterfactual(name: str, s: dict, target: str, a: dict, exact: bool = False) -> None:
    f = fam(name)
    if a["status"] in ("optimal", "feasible") and f.time and a.get("wait") and a["changes"]:
        assert not R.permits(f, a["state"], target, exact=exact), (s, target, a)   # not at once
        assert _after_wait(f, a, target, exact), (s, target, a)
    elif a["status"] in ("optimal", "feasible"):
        assert R.permits(f, a["state"], target, exact=exact), (s, target, a["state"])
        for k in R.SCALARS:
            if k not in R.ACTIONABLE:
                assert a["state"].get(k) == s.get(k), (k, s, a["state"])
    elif a["status"] == "infeasible":
        assert reachable(f, s, target) is None, (s, target, reachable(f, s, target))
    else:
        assert a["status"] == "unknown", a
        d = R.decide(f, s, exact=exact)
        assert any(d.status[c] == "bad" for c in f.requires[target]), (s, target, a)


def _counterfactuals(name: str, seed: int, n: int, **options) -> dict:
    env = envelope(name)
    seen = {}
    rng = random.Random(seed)
    for s in explain_states(name, seed, n, bad=0.02):
        if rng.random() < 0.7:
            s = dict(s, **{"env.visibility": rng.choice([0.7, 0.9, 0.95])})
        for target in ("continue", "slow"):
            if R.permits(fam(name), s, target, exact=options.get("exact", False)):
                continue
            a = env.counterfactual(s, target, **options).to_json()
            _check_counterfactual(name, s, target, a, exact=options.get("exact", False))
            seen[a["status"]] = seen.get(a["status"], 0) + 1
    return seen


@pytest.mark.parametrize("name", ["plain", "collections", "time"])
def test_counterfactual(name):
    seen = _counterfactuals(name, 23, 30)
    assert seen.get("optimal", 0) + seen.get("feasible", 0) >= 1, seen


def test_counterfactual_with_members_and_an_enum_to_change():
    s = {"human.x": 1.0, "human.y": 0.0, "human.zone": "cell", "robot.x": 0.5, "robot.y": 0.0, "env.visibility": 0.657,
         "env.door_closed": False, "crew": [{"x": 0.5, "y": -1.941, "role": "visitor", "id": "w0"},
                                             {"x": 1.0, "y": 1.5, "role": "picker"}, {"x": 3.0, "y": 2.5, "role": "picker", "id": "w2"}]}
    assert reachable(fam("collections"), s, "continue") is not None
    a = envelope("collections").counterfactual(s, "continue").to_json()
    assert a["status"] == "optimal"
    _check_counterfactual("collections", s, "continue", a)


@pytest.mark.parametrize("name", ["uncertainty", "all"])
def test_counterfactual_exact_answer_for_point_readings(name):
    """With --exact the answer is for exact readings: the reference deciding exactly permits it."""
    _counterfactuals(name, 23, 14, exact=True)


@pytest.mark.parametrize("name", ["uncertainty", "all"])
def test_counterfactual_under_declared_uncertainty(name):
    """By default, on a spec that declares uncertainty, the answer is for the robust controller."""
    seen = _counterfactuals(name, 23, 14)
    assert seen.get("optimal", 0) + seen.get("feasible", 0) >= 1, seen


@pytest.mark.parametrize("name", ["uncertainty", "all"])
def test_counterfactual_robust(name):
    seen = _counterfactuals(name, 23, 14, robust=True)
    assert seen.get("optimal", 0) + seen.get("feasible", 0) >= 1, seen


def _what_ifs(name: str, seed: int, n: int, keep=crew_list_ok):
    rng = random.Random(seed)
    env = envelope(name)
    for i, s in enumerate(s for s in explain_states(name, seed, 4 * n) if keep(s)):
        if i == n:
            return
        changes = {"human.x": rng.choice([-2.0, 0.5, 1.5, 3.0]), "human.zone": rng.choice(R.ZONES),
                   "env.door_closed": rng.random() < 0.5}
        changes = dict(rng.sample(sorted(changes.items()), rng.choice([1, 2, 3])))
        a = env.what_if(s, changes, target="continue").to_json()
        s2 = dict(s, **changes)
        r = R.decide(fam(name), s2)
        yield s, changes, a, r


@pytest.mark.parametrize("name", FAMILIES)
def test_what_if(name):
    for s, changes, a, r in _what_ifs(name, 24, 25):
        assert a["behaviour"] == r.behaviour, (s, changes, a["behaviour"], r.behaviour)
        assert a["decision"]["binding"] == r.binding, (s, changes)
        assert a["target_permitted"] == R.permits(fam(name), dict(s, **changes), "continue"), (s, changes)


@pytest.mark.parametrize("name", ["collections", "all"])
def test_what_if_keeps_a_bad_member_list(name):
    """A member list that is a bad reading (more than max members) stays one in S': fail-safe."""
    for s, changes, a, r in _what_ifs(name, 24, 10, keep=lambda s: not crew_list_ok(s)):
        assert a["behaviour"] == r.behaviour, (s, changes, a["behaviour"], r.behaviour)


# ---------------------------------------------------------------- the CLI of the explanations

@pytest.mark.parametrize("name", FAMILIES)
def test_explain_cli(name, tmp_path):
    f = fam(name)
    s = next(s for s in explain_states(name, 25, 60) if R.decide(f, s).binding and not R.permits(f, s, "continue"))
    path = write_state(tmp_path / "s.json", s)
    r = R.decide(f, s)
    _, why, _ = cli("why", f.spec, "--state", path, "--json")
    assert why["binding"] == r.binding
    _, wn, _ = cli("why-not", f.spec, "--state", path, "--behaviour", "continue", "--json")
    assert [v["constraint"] for v in wn["violated"]] == R.violated(f, s, "continue")
    args = ["--robust"] if f.uncertain else []
    _, cf, _ = cli("counterfactual", f.spec, "--state", path, "--target", "continue", "--json", *args)
    _check_counterfactual(name, s, "continue", cf)
    _, wi, _ = cli("what-if", f.spec, "--state", path, "--set", "human.x=3.0", "--target", "continue", "--json")
    assert wi["behaviour"] == R.decide(f, dict(s, **{"human.x": 3.0})).behaviour
