"""Explanations about the controller as it computes (float64): on envelopes whose boundary
states exist only through float64 rounding (products by 0.1 / 0.3, sums that round, a
square root), the counterfactual finds the state the runtime permits, why-not calls it
fixable, and each answer is checked against the runtime's own decision and a brute-force
walk over the neighbouring float64 values."""
from __future__ import annotations

import math
from fractions import Fraction

import pytest

from certexplain import Envelope
from certexplain.loader import load_text

SPEC = """
[envelope]
id = "fb"
version = "1"
[state.env]
x = {{ type = "real", range = [{lo}, {hi}], actionable = true }}
[constraints.c]
holds = "{holds}"
[behaviours]
go = {{ requires = ["c"], fallback = "stop" }}
stop = {{ terminal = true }}
[policy]
nominal = "go"
"""

# (condition, range, start, the float64 state the controller permits at least cost)
BOUNDARY = [
    ("-0.3*env.x >= 3", (-10, -2), -5.0, -10.0),              # -0.3*-10 == 3.0 in float64
    ("0.1*env.x >= 1.1", (0, 11), 4.0, 11.0),                  # 0.1*11 == 1.1
    ("0.7*env.x >= 14", (0, 20), 1.0, 20.0),                   # 0.7*20 == 14.0
    ("env.x + 0.2 >= 0.30000000000000004", (-1, 0.1), 0.0, 0.1),   # 0.1 + 0.2 rounds up
    ("sqrt(env.x) >= 1.4142135623730951", (0, 2), 1.0, 2.0),  # sqrt(2) rounds up
]


def _env(holds, lo, hi):
    return Envelope(load_text(SPEC.format(holds=holds, lo=lo, hi=hi), "fb.toml"))


def _permits(env, x):
    return env.decide({"env.x": x}).behaviour == "go"


def _exactly_infeasible(holds, lo, hi):
    """Exact reals on the constants' own float values: no state of the range holds."""
    env = _env(holds, lo, hi)
    from certexplain.solve import Session, Deadline
    s = Session(env.encoding("exact"), Deadline(None))
    return s.check(s.holds("c")) == "unsat"


@pytest.mark.parametrize("holds,rng,start,want", BOUNDARY)
def test_a_state_only_float64_permits_is_found(holds, rng, start, want):
    env = _env(holds, *rng)
    assert _exactly_infeasible(holds, *rng)          # the case the exact search misses
    assert _permits(env, want)                       # and the controller permits
    ans = env.counterfactual({"env.x": start}, "go", timeout=10)
    assert ans.status == "optimal", ans.to_json()
    assert ans.state["env.x"] == want
    assert _permits(env, ans.state["env.x"])
    assert ans.cost == abs(want - start)
    assert ans.lower_bound <= ans.cost
    # brute force: no float64 state between the start and the answer is permitted
    x, step = want, math.copysign(math.inf, start - want)
    for _ in range(2000):
        x = math.nextafter(x, step)
        assert not _permits(env, x), x
    wn = env.why_not({"env.x": start}, "go")
    assert wn.fixable is True and wn.blocking_cores == [], wn.to_json()


@pytest.mark.parametrize("metric", ["l0", "linf", "l2"])
def test_every_metric_reaches_the_float_boundary(metric):
    env = _env("-0.3*env.x >= 3", -10, -2)
    ans = env.counterfactual({"env.x": -5.0}, "go", metric=metric, timeout=10)
    assert ans.status in ("optimal", "feasible"), ans.to_json()
    assert ans.state["env.x"] == -10.0 and _permits(env, -10.0)


UNREACHABLE = [
    ("-0.3*env.x >= 3.0000000000000004", (-10, -2), -5.0),    # float64 gives 3.0 at most
    ("0.1*env.x >= 1.1000000000000003", (0, 11), 4.0),
    ("sqrt(env.x) >= 1.4142135623730954", (0, 2), 1.0),
]


@pytest.mark.parametrize("holds,rng,start", UNREACHABLE)
def test_what_the_controller_never_permits_stays_infeasible(holds, rng, start):
    env = _env(holds, *rng)
    lo, hi = rng
    # brute force near the range end that comes closest
    x = float(hi if holds.startswith(("0.1", "sqrt")) else lo)
    for _ in range(2000):
        assert not _permits(env, x), x
        x = math.nextafter(x, start)
    ans = env.counterfactual({"env.x": start}, "go", timeout=10)
    assert ans.status == "infeasible", ans.to_json()
    wn = env.why_not({"env.x": start}, "go")
    assert wn.fixable is False and wn.blocking_cores == [("c",)]


def test_already_permitted_by_the_controller_needs_no_change():
    env = _env("-0.3*env.x >= 3", -10, -2)
    ans = env.counterfactual({"env.x": -10.0}, "go")
    assert ans.status == "optimal" and ans.cost == 0 and ans.changes == {}


def test_interior_boundary_answer_is_permitted_and_near_the_float_optimum():
    """The exact optimum lies inside the range: the answer is a state the runtime permits
    whose cost is within the tolerance of the cheapest float64 state (walked by ulps)."""
    env = _env("0.1*env.x >= 1.1", 0, 20)
    ans = env.counterfactual({"env.x": 4.0}, "go", timeout=10)
    assert ans.status == "optimal"
    assert _permits(env, ans.state["env.x"])
    x = 11.0                                   # the float64 boundary: walk down to it
    while _permits(env, math.nextafter(x, 0)):
        x = math.nextafter(x, 0)
    while not _permits(env, x):
        x = math.nextafter(x, 20)
    best = Fraction(x) - 4
    assert Fraction(ans.cost) - best <= Fraction(1, 10 ** 6) + best / 10 ** 4
    assert Fraction(ans.lower_bound) <= Fraction(ans.cost)
