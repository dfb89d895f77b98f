"""The rounding-error bound of a margin (explain/rounding_error.py) holds: at random states
of random envelopes (linear ones of the MILP oracle, products by decimals, sums, sqrt),
the runtime's float64 margin differs from the exact margin on the same floats by no more
than the bound; and a margin relaxed by it keeps every state the controller permits."""
from __future__ import annotations

import math
import random
from fractions import Fraction

import pytest

from certexplain import Envelope
from certexplain.backends.exact import value
from certexplain.explain.controller import relaxed
from certexplain.explain.rounding_error import error_bound
from certexplain.loader import load_text

from milp_oracle import random_case

SPEC = """
[envelope]
id = "re"
version = "1"
[state.env]
x = {{ type = "real", range = [-10, 10], actionable = true }}
y = {{ type = "real", range = [0, 1000], actionable = true }}
[constraints.c]
holds = "{holds}"
[behaviours]
go = {{ requires = ["c"], fallback = "stop" }}
stop = {{ terminal = true }}
[policy]
nominal = "go"
"""

NONLINEAR = [
    "0.1*env.x + 0.2*env.y >= 0.3",
    "-0.3*env.x - 0.7*env.y + 1e-3 <= 3",
    "sqrt(env.y) - 0.1*env.x >= 1.4142135623730951",
    "sqrt(env.y + 0.1) >= env.x / 3",
    "max(0.1*env.x, 0.3*env.y) >= 2.2 or env.x - 0.3 >= 0.1",
]


def _check(env, cid, rng, n=300):
    low = env.lowering("exact")
    m = low.margin(env.spec.constraints[cid].holds)
    e = error_bound(m, low.intervals)
    assert e is not None
    names = [v for v in env.spec.variables]
    for _ in range(n):
        state = {}
        for v in names:
            lo, hi = env.spec.variables[v].range
            x = rng.uniform(lo, hi)
            state[v] = rng.choice([x, round(x, 1), float(lo), float(hi)])
        got = Fraction(env.margins(state)[cid])           # the runtime, float64
        exact = value(m, state)[0]
        assert abs(got - exact) <= e, (cid, state, float(got - exact), float(e))


@pytest.mark.parametrize("holds", NONLINEAR)
def test_bound_holds_on_decimals_sums_and_roots(holds):
    env = Envelope(load_text(SPEC.format(holds=holds), "re.toml"))
    _check(env, "c", random.Random(holds))


def test_bound_holds_on_random_linear_envelopes():
    rng = random.Random(5)
    for _ in range(25):
        case = random_case(rng)
        env = Envelope(load_text(case.toml(), "oracle.toml"))
        for cid in env.spec.constraints:
            _check(env, cid, rng, n=60)


def test_a_bound_is_tight_enough_and_absent_where_it_cannot_be_given():
    env = Envelope(load_text(SPEC.format(holds="-0.3*env.x >= 3"), "re.toml"))
    low = env.lowering("exact")
    e = error_bound(low.margin(env.spec.constraints["c"].holds), low.intervals)
    assert 0 < e < 1e-14                          # a few ulps of the largest value, 3
    env = Envelope(load_text(SPEC.format(holds="env.x / env.y >= 3"), "re.toml"))
    low = env.lowering("exact")
    assert error_bound(low.margin(env.spec.constraints["c"].holds), low.intervals) is None
    assert relaxed(env, "c", {}) is None
