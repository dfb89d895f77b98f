"""Unit inference: units multiply through * / ** and sqrt; bare numbers adapt to context."""
from __future__ import annotations

import pytest

from certexplain.loader import load_text
from certexplain.units import DIMENSIONLESS, parse_unit, unit_mismatches

SPEC = """
[envelope]
id = "u"
version = "0"
[parameters]
d = {{ value = 1.0, unit = "m" }}
t = {{ value = 2.0, unit = "s" }}
a = {{ value = 0.5, unit = "m/s^2" }}
c = {{ value = 0.7 }}
[state.g]
x = {{ type = "real", unit = "m", range = [0, 10] }}
y = {{ type = "real", unit = "m", range = [0, 10] }}
v = {{ type = "real", unit = "m/s", range = [0, 2] }}
q = {{ type = "real", range = [0, 1] }}
[constraints.c]
holds = "{expr}"
[behaviours]
stop = {{ requires = ["c"], terminal = true }}
[policy]
nominal = "stop"
"""


def mismatches(expr: str):
    return unit_mismatches(load_text(SPEC.format(expr=expr), "u.toml"))


@pytest.mark.parametrize("expr", [
    "g.x >= P.d",
    "sqrt(g.x**2 + g.y**2) >= P.d",             # sqrt halves m^2
    "g.v * P.t + 0.5 * P.a * P.t**2 <= g.x",    # m/s * s + m/s^2 * s^2 = m
    "g.x / P.t <= g.v",
    "g.x + 1 >= 2",                             # literals take the unit m
    "g.v**2 / (2 * P.a) <= g.x - P.d",
    "g.q >= P.c",                               # both undeclared: nothing to compare
    "g.q >= P.d",                               # undeclared units are never reported
    "min(g.x, P.d) <= max(g.y, 3)",
    "(g.x if g.v > 1 else P.d) >= 0",
])
def test_consistent_units(expr):
    assert mismatches(expr) == []


@pytest.mark.parametrize("expr, units", [
    ("g.x >= g.v", ("[m]", "[m/s]")),
    ("g.x + g.v >= 0", ("[m]", "[m/s]")),
    ("g.x - P.t <= 3", ("[m]", "[s]")),
    ("g.x * g.y >= P.d", ("[m^2]", "[m]")),
    ("g.v * P.t**2 <= g.x", ("[m*s]", "[m]")),
    ("min(g.x, g.v) >= 0", ("[m]", "[m/s]")),
    ("(g.x if g.q > 0.5 else g.v) >= 0", ("[m]", "[m/s]")),
    ("sqrt(g.x) >= P.d", ("[m^1/2]", "[m]")),
])
def test_mismatched_units(expr, units):
    found = mismatches(expr)
    assert len(found) == 1 and found[0][0] == "c"
    assert all(u in found[0][1] for u in units), found


def test_unit_algebra():
    assert parse_unit("kg*m/s**2") == parse_unit("kg m s^-2") == parse_unit("m*kg/s/s")
    assert parse_unit("1") == DIMENSIONLESS and parse_unit(None) is None
    assert parse_unit("m") ** 2 / parse_unit("m") == parse_unit("m")
    assert str(parse_unit("m/s^2")) == "m/s^2"
