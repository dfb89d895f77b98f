"""The numpy batch over padded member columns agrees with the runtime, row by row.

The batch reduces nested quantifiers of one kind (min of min, all of all) in one pass over
their axes, drops a square root's `x >= 0` guard where x is a sum of squares, and frees
its temporaries as it goes; these tests hold it to the runtime evaluator (a loop over the
present members) on the shipped Euclidean specs and on nestings of every kind, with member
counts 0..max — an empty inner collection in particular, where the inner `all` is +inf."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import certexplain
from certexplain.loader import load_text

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"

NESTED = """
[envelope]
id = "nested"
version = "1"
[parameters]
d = { value = 2.0, unit = "m" }
[state.robot]
x = { type = "real", unit = "m", range = [-10, 10] }
[collections.workers]
max = 4
[collections.workers.vars]
x = { type = "real", unit = "m", range = [-10, 10] }
y = { type = "real", unit = "m", range = [-10, 10] }
ok = { type = "bool" }
[collections.forklifts]
max = 3
absent = "empty"
[collections.forklifts.vars]
x = { type = "real", unit = "m", range = [-10, 10] }
y = { type = "real", unit = "m", range = [-10, 10] }
moving = { type = "bool" }
[constraints.min_min]
holds = "all(all(sqrt((w.x - f.x)**2 + (w.y - f.y)**2) >= P.d or not f.moving for f in forklifts) for w in workers)"
[constraints.any_any]
holds = "any(any(abs(w.x - f.x) <= 1 for f in forklifts) for w in workers)"
[constraints.all_any]
holds = "all(any(abs(w.x - f.x) <= 3 for f in forklifts) or w.ok for w in workers)"
[constraints.any_all]
holds = "any(all(w.y - f.y >= -5 for f in forklifts) for w in workers)"
[constraints.common_member]
holds = "all(all(abs(w.x - f.x) >= 0.5 for f in forklifts) for w in workers) or any(all(abs(w.x - f.x) >= 0.5 for f in forklifts) and w.ok for w in workers)"
[constraints.min_of_min_and_row]
holds = "all(min(abs(w.x - robot.x), min(abs(w.y - f.y) for f in forklifts)) >= 0.25 for w in workers)"
[constraints.three]
holds = "all(all(all(abs(a.x - f.x) + abs(b.x - f.x) >= 0.5 for f in forklifts) for b in workers) for a in workers)"
[constraints.divided]
holds = "all(all(w.x / (f.x - robot.x) <= 4 for f in forklifts) for w in workers)"
[behaviours]
go = { requires = ["min_min", "any_any", "all_any", "any_all", "common_member", "min_of_min_and_row", "three", "divided"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


def _value(var, rng):
    kind = var.type.kind
    if kind == "bool":
        return bool(rng.random() < 0.5)
    if kind == "enum":
        return str(rng.choice(var.type.values))
    lo, hi = var.range
    if kind == "int":
        return int(rng.integers(lo, hi + 1))
    return float(rng.uniform(lo, hi) if rng.random() < 0.8 else rng.choice([lo, hi, 0.0]))


def random_rows(env, n: int, seed: int) -> list[dict]:
    """States over the whole declared domain, each collection with 0..max members (0 and
    max often), some members placed on top of one another."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        s = {v: _value(var, rng) for v, var in env.spec.variables.items()}
        for cname, coll in env.spec.collections.items():
            k = int(rng.choice([0, coll.max, int(rng.integers(0, coll.max + 1))]))
            s[cname] = [{f: _value(var, rng) for f, var in coll.fields.items()} for _ in range(k)]
        if s.get("workers") and s.get("forklifts") and rng.random() < 0.3:
            w = s["workers"][0]
            s["forklifts"][0].update(x=w["x"], y=w["y"])
        rows.append(s)
    return rows


def columns(env, rows: list[dict]) -> dict:
    """Counts and (n, max) padded member columns; padding holds junk that is never read."""
    out: dict = {v: np.array([r[v] for r in rows]) for v in env.spec.variables}
    for cname, coll in env.spec.collections.items():
        out[cname] = np.array([len(r[cname]) for r in rows])
        for f, var in coll.fields.items():
            junk = {"real": np.nan, "int": -7, "bool": True, "enum": "zzz"}[var.type.kind]
            grid = [[m[f] for m in r[cname]] + [junk] * (coll.max - len(r[cname])) for r in rows]
            out[f"{cname}.{f}"] = np.array(grid)
    return out


def assert_rows_agree(env, rows: list[dict]) -> None:
    b = env.decide_batch(columns(env, rows))
    for i, r in enumerate(rows):
        d = env.decide(r)
        assert b.behaviour[i] == d.behaviour, (i, r, d.margins, {c: m[i] for c, m in b.margins.items()})
        for cid, m in d.margins.items():
            bm = b.margins[cid][i]
            assert bm == m or math.isclose(bm, m, rel_tol=1e-12, abs_tol=1e-12), (cid, bm, m, r)


@pytest.mark.parametrize("name", ["construction-crowd.toml", "ssm_multi_human.toml"])
def test_the_shipped_euclidean_specs(name):
    env = certexplain.load(SPECS / name)
    assert_rows_agree(env, random_rows(env, 400, seed=11))


def test_nested_quantifiers_of_every_kind():
    env = certexplain.Envelope(load_text(NESTED, "nested.toml"))
    rows = random_rows(env, 600, seed=12)
    assert_rows_agree(env, rows)
    d = [env.decide(r) for r in rows]
    for cid in env.spec.constraints:               # each constraint both holds and fails
        assert {m.margins[cid] >= 0 for m in d} == {True, False}, cid


def test_workers_and_no_forklifts_leave_the_room():
    """An inner `all` over no forklifts is +inf: the worker-forklift constraint holds."""
    env = certexplain.load(SPECS / "construction-crowd.toml")
    s = {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.0, "env.visibility": 0.9,
         "workers": [{"x": 5.0, "y": 0.0}], "forklifts": []}
    assert env.decide(s).behaviour == "continue"
    b = env.decide_batch(columns(env, [s]))
    assert b.behaviour[0] == "continue" and b.margins["fork_room"][0] == math.inf


def test_fused_reductions_still_fail_safe():
    """Fused or not, a bad member field or too many members violates what reads them."""
    env = certexplain.load(SPECS / "construction-crowd.toml")
    good = {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.0, "env.visibility": 0.9,
            "workers": [{"x": 5.0, "y": 0.0}], "forklifts": [{"x": 9.0, "y": 0.0, "moving": True}]}
    cols = columns(env, [good, good, good])
    cols["forklifts.x"] = cols["forklifts.x"].astype(float)
    cols["forklifts.x"][1, 0] = np.nan                  # a present forklift's bad x
    cols["forklifts"][2] = env.spec.collections["forklifts"].max + 1
    b = env.decide_batch(cols)
    assert b.margins["fork_room"][0] > 0 and b.behaviour[0] == "continue"
    assert b.margins["fork_room"][1] == b.margins["fork_room"][2] == -math.inf
    assert b.margins["proximity"][1] > 0 and list(b.behaviour[1:]) == ["slow", "slow"]


def test_the_generated_code_fuses_and_frees():
    env = certexplain.load(SPECS / "construction-crowd.toml")
    src = env._batch.source
    assert "axis=(1, 2)" in src and "del " in src
    assert ">= 0.0" not in src                          # no sqrt guard on a sum of squares


HOISTED = """
[envelope]
id = "hoisted"
version = "1"
[state.robot]
v = { type = "real", range = [0, 2] }
[collections.workers]
max = 3
[collections.workers.vars]
x = { type = "real", range = [0, 10] }
[constraints.reach]
holds = "all(w.x >= 1 / robot.v for w in workers)"
[constraints.speed]
holds = "all(w.x >= robot.v * robot.v + 1 for w in workers)"
[behaviours]
go = { requires = ["reach", "speed"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


def test_loop_invariants_are_computed_once_and_only_when_they_cannot_fail():
    """The runtime computes `robot.v * robot.v + 1` once, before the loop over workers; it
    leaves `1 / robot.v` in the loop: with no workers nothing is divided (the constraint
    holds), with one a division by zero violates it."""
    env = certexplain.Envelope(load_text(HOISTED, "hoisted.toml"))
    src = env.source
    first = src.index(" in q0_0:")
    second = src.index(" in q0_0:", first + 1)
    assert first < src.index("/ v0") < second                  # in the first loop
    assert first < src.index("v0 * v0") < second               # before the second
    none = env.decide({"robot.v": 0.0, "workers": []})
    assert none.behaviour == "go" and none.margins["reach"] == math.inf
    one = env.decide({"robot.v": 0.0, "workers": [{"x": 5.0}]})
    assert one.margins["reach"] == -math.inf and one.margins["speed"] == 4.0
    assert_rows_agree(env, random_rows(env, 200, seed=13) + [
        {"robot.v": 0.0, "workers": []}, {"robot.v": 0.0, "workers": [{"x": 5.0}]}])
