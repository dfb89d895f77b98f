"""Counterfactuals over members with Euclidean distances, proved optimal part by part
(explain/separate.py), checked against closed forms the engine does not use.

Oracles. A worker inside the disc of radius r around the robot leaves it cheapest (l2)
radially: r - d. In l1 the cheapest exit moves one coordinate (the l1 ball is a diamond, and
a distance is largest at one of its vertices): min over the two axes of sqrt(r^2 - b^2) - |a|.
For the SSM spec the robot's speed is a shared actionable variable: the oracle takes the
members' closed forms at each speed of a fine grid (every grid point is a real state, so
its minimum is an upper bound U of the optimum) and the engine must prove a lower bound
<= U and answer within the tolerance of U."""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

import certexplain
from certexplain.explain.problem import Problem, Search, tolerance
from certexplain.explain.separate import split
from certexplain.loader import load_text
from certexplain.members import instance, slot_state
from certexplain.solve import Deadline

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"


def site(workers: int = 5) -> certexplain.Envelope:
    """The construction site with room for five workers (the shipped spec holds four)."""
    text = (SPECS / "construction-crowd.toml").read_text().replace("max = 4", f"max = {workers}", 1)
    return certexplain.Envelope(load_text(text, "construction-crowd.toml"))


@pytest.fixture(scope="module")
def ssm():
    return certexplain.load(SPECS / "ssm_multi_human.toml")


def l2_exit(d: float, r: float) -> float:
    return max(0.0, r - d)


def l1_exit(a: float, b: float, r: float) -> float:
    if a * a + b * b >= r * r:
        return 0.0
    return min(math.sqrt(r * r - b * b) - abs(a), math.sqrt(r * r - a * a) - abs(b))


def placed(rng, n_close: int, n_far: int, r: float) -> list[tuple[float, float]]:
    close = [(float(rng.uniform(0.3, 0.9) * r * math.cos(t)), float(rng.uniform(0.3, 0.9) * r * math.sin(t)))
             for t in rng.uniform(0, 2 * math.pi, n_close)]
    far = [(float(rng.uniform(1.4, 3) * r * math.cos(t)), float(rng.uniform(1.4, 3) * r * math.sin(t)))
           for t in rng.uniform(0, 2 * math.pi, n_far)]
    return close + far


def site_state(points) -> dict:
    return {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.5, "env.visibility": 0.9,
            "forklifts": [{"x": 25.0, "y": 25.0, "moving": True}],
            "workers": [{"id": f"w{i}", "x": x, "y": y} for i, (x, y) in enumerate(points, 1)]}


def moved_members(a) -> set[str]:
    return {k.split("]")[0] + "]" if "[" in k else k for k in a.changes}


def assert_proved(env, s, a, oracle: float, target: str):
    assert a.status == "optimal", (a.status, a.reason, a.cost, a.lower_bound)
    assert a.lower_bound <= oracle + 1e-12, (a.lower_bound, oracle)     # sound
    assert a.cost <= oracle + float(tolerance(oracle)) + 1e-9, (a.cost, oracle)
    assert a.cost - a.lower_bound <= float(tolerance(a.cost)) + 1e-12
    assert env.permitted(target, a.state)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("metric", ["l1", "l2"])
def test_two_of_five_workers_leave_the_safety_zone_at_the_closed_form(metric, seed):
    env = site()
    rng = np.random.default_rng(seed)
    pts = placed(rng, 2, 3, 1.5)
    s = site_state(pts)
    t = time.perf_counter()
    a = env.counterfactual(s, "continue", metric=metric, timeout=15)
    took = time.perf_counter() - t
    if metric == "l2":
        oracle = math.sqrt(sum(l2_exit(math.hypot(x, y), 1.5) ** 2 for x, y in pts))
    else:
        oracle = sum(l1_exit(x, y, 1.5) for x, y in pts)
    assert_proved(env, s, a, oracle, "continue")
    assert moved_members(a) == {"workers[w1]", "workers[w2]"}
    assert took < 20


def test_the_l0_answer_moves_one_coordinate_of_each_worker():
    env = site()
    pts = [(0.7, 0.3), (-0.4, 0.9), (6.0, 1.0), (-7.0, 2.0), (3.0, -5.0)]
    a = env.counterfactual(site_state(pts), "continue", metric="l0", timeout=15)
    assert a.status == "optimal" and a.cost == 2.0 and a.lower_bound == 2.0
    assert sorted(a.changes) == ["workers[w1].x", "workers[w2].y"]


def ssm_state(points, speed: float) -> dict:
    return {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": speed,
            "humans": [{"id": f"h{i}", "x": x, "y": y, "speed": 0.0} for i, (x, y) in enumerate(points, 1)]}


def protective(v: float) -> float:
    """ISO/TS 15066 S_p for a human standing still (the spec's parameters)."""
    return 1.6 * (0.1 + 0.3) + 0.208 + 0.1 + 0.05 + v * 0.1 + v * v / (2 * 5.0)


def ssm_oracle(points, v0: float, metric: str) -> float:
    best = math.inf
    for v in sorted(set(np.linspace(0.0, 1.5, 3001).tolist()) | {v0}):
        r = protective(v)
        if metric == "l1":
            c = abs(v - v0) + sum(l1_exit(x, y, r) for x, y in points)
        else:
            c = math.sqrt((v - v0) ** 2 + sum(l2_exit(math.hypot(x, y), r) ** 2 for x, y in points))
        best = min(best, c)
    return best


@pytest.mark.parametrize("metric", ["l1", "l2"])
def test_ssm_two_of_five_humans_with_the_speed_shared(ssm, metric):
    """The robot's speed is read by every human's constraint: each human's part gets a
    share of its cost (l1: it stays; l2: it drops a little, and the shares come from the
    candidate's first-order conditions)."""
    pts = [(0.6, 0.3), (-0.5, 0.6), (4.0, 4.0), (-5.0, 2.0), (3.0, -6.0)]
    s = ssm_state(pts, 0.2)
    a = ssm.counterfactual(s, "full_speed", metric=metric, timeout=15)
    assert_proved(ssm, s, a, ssm_oracle(pts, 0.2, metric), "full_speed")
    assert {"humans[h1]", "humans[h2]"} <= moved_members(a) <= {"humans[h1]", "humans[h2]", "robot.speed"}


@pytest.mark.parametrize("seed", range(4))
def test_ssm_random_crowds_against_the_speed_grid(ssm, seed):
    rng = np.random.default_rng(100 + seed)
    v0 = float(rng.uniform(0.1, 1.2))
    pts = placed(rng, 2, 3, protective(v0))
    s = ssm_state(pts, v0)
    oracle = ssm_oracle(pts, v0, "l2")
    a = ssm.counterfactual(s, "full_speed", metric="l2", timeout=15)
    assert_proved(ssm, s, a, oracle, "full_speed")
    assert "robot.speed" in a.changes                  # l2: a little slower helps everyone


def test_many_humans_pulling_the_speed_down(ssm):
    """Five humans just inside their distance: the speed drops, and each human moves the
    little that is left (the shares from the first-order conditions of the polished
    candidate)."""
    pts = [(1.05 * math.cos(t), 1.05 * math.sin(t)) for t in np.linspace(0, 2 * math.pi, 6)[:5]]
    s = ssm_state(pts, 0.6)
    oracle = ssm_oracle(pts, 0.6, "l1")
    a = ssm.counterfactual(s, "full_speed", metric="l1", timeout=15)
    assert_proved(ssm, s, a, oracle, "full_speed")
    assert "robot.speed" in a.changes and len(moved_members(a)) == 6


# when the question separates, and when not ---------------------------------------------------
PAIRS = """
[envelope]
id = "pairs"
version = "1"
[parameters]
d = { value = 1.0, unit = "m" }
[state.robot]
x = { type = "real", unit = "m", range = [-10, 10] }
[collections.workers]
max = 4
[collections.workers.vars]
x = { type = "real", unit = "m", range = [-10, 10], actionable = true }
y = { type = "real", unit = "m", range = [-10, 10], actionable = true }
[constraints.apart]
holds = "all(all(sqrt((a.x - b.x)**2 + (a.y - b.y)**2) >= P.d or a.x == b.x and a.y == b.y for b in workers) for a in workers)"
[constraints.robot]
holds = "all(abs(w.x - robot.x) >= 0.5 for w in workers)"
[behaviours]
go = { requires = ["apart", "robot"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


def parts_of(env, s, target, metric="l1"):
    s = env.state(s)
    inst = instance(env, s)
    prob = Problem(inst, slot_state(env, s), target, metric)
    return split(prob, Search(prob, Deadline(5)))


def test_members_read_together_are_one_part():
    env = certexplain.Envelope(load_text(PAIRS, "pairs.toml"))
    s = {"robot.x": 0.0, "workers": [{"id": "a", "x": 1.0, "y": 0.0}, {"id": "b", "x": 1.5, "y": 0.0}]}
    assert parts_of(env, s, "go") is None              # every atom of `apart` reads both


def test_the_site_separates_into_one_part_per_worker_and_ssm_shares_the_speed(ssm):
    got = parts_of(site(), site_state([(0.7, 0.3), (-0.4, 0.9), (6.0, 1.0)]), "continue")
    parts, shared, _ = got
    assert shared == [] and sorted(p.free[0].split("]")[0] for p in parts) == \
        ["workers[w1", "workers[w2", "workers[w3"]
    got = parts_of(ssm, ssm_state([(0.6, 0.3), (-0.5, 0.6), (4.0, 4.0)], 0.2), "full_speed")
    parts, shared, common = got
    assert shared == ["robot.speed"] and len(parts) == 3
    assert all("robot.speed" in p.free for p in parts)
    assert common                                      # the speed limit reads the speed alone
    assert parts_of(ssm, ssm_state([(0.6, 0.3), (-0.5, 0.6)], 0.2), "full_speed", "l0") is None
