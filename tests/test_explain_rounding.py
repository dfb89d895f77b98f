"""Outward rounding: printed numbers are short, lie further along the move than the exact
answer, stay in range, and - exactly as printed - satisfy the target's requirements."""
from __future__ import annotations

import json
from decimal import Decimal
from fractions import Fraction

from hypothesis import HealthCheck, given, settings, strategies as st

from certexplain import Envelope
from certexplain.explain.problem import Problem
from certexplain.explain.rounding import printable, round_to, verified
from certexplain.loader import load_text

fractions = st.fractions(min_value=-10, max_value=10, max_denominator=10 ** 9)


@settings(max_examples=200, deadline=None)
@given(fractions, fractions, st.integers(0, 8))
def test_round_away_moves_outward_and_is_short(x, x0, digits):
    r = round_to(x, x0, digits, -10, 10, 1)
    assert -10 <= r <= 10
    if x == x0:
        assert r == float(x0)
        return
    text = repr(r)                       # the printed decimal (its float may sit below it)
    assert abs(Fraction(text) - x0) >= abs(x - x0) or r in (-10, 10)
    if "e" not in text:
        assert -Decimal(text).as_tuple().exponent <= max(digits, 1)


RING = """
[envelope]
id = "ring"
version = "1"
[parameters]
r = { value = 1.5 }
[state.h]
x = { type = "real", range = [-5, 5], actionable = true }
y = { type = "real", range = [-5, 5], actionable = true }
[define]
dist = "sqrt(h.x * h.x + h.y * h.y)"
[constraints.out]
holds = "dist >= P.r"
[behaviours]
go = { requires = ["out"], fallback = "halt" }
halt = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.floats(-1.4, 1.4).map(lambda v: round(v, 3)), st.floats(0.01, 6.28))
def test_printed_boundary_points_recheck(x, angle):
    """Exact points on the circle (algebraic in general) print as decimals that re-check."""
    import math
    env = Envelope(load_text(RING))
    base = {"h.x": x, "h.y": 0.0}
    prob = Problem(env, base, "go", "l1")
    exact = {"h.x": Fraction(1.5 * math.cos(angle)), "h.y": Fraction(1.5 * math.sin(angle))}

    def cost(vals):
        return sum(abs(Fraction(vals[v]) - Fraction(base[v])) for v in vals)
    assert prob.cost_of(exact) == cost(exact)
    got = printable(prob, exact, cost(exact) + Fraction(1, 10 ** 4))
    assert got is not None
    full, c = got
    printed = json.loads(json.dumps(full))
    assert verified(env, printed, ("out",))
    assert env.permitted("go", printed)
    assert c <= cost(exact) + Fraction(1, 10 ** 4)
