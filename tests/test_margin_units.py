"""Margins carry the unit of the quantities compared: `unit` beside `margin` in decide's
JSON and table; `%` is dimensionless."""
from __future__ import annotations

import json

import pytest

from certexplain.cli import main
from certexplain.envelope import Envelope
from certexplain.loader import load_text
from certexplain.units import DIMENSIONLESS, margin_units, parse_unit, unit_mismatches
from conftest import CONSTRUCTION, CONSTRUCTION_BASE

SPEC = """
[envelope]
id = "u"
version = "0"
[parameters]
area = {{ value = 4.0, unit = "m^2" }}
d    = {{ value = 1.0, unit = "m" }}
s    = {{ value = 0.5, unit = "m/s" }}
frac = {{ value = 0.2, unit = "1" }}
bare = {{ value = 3.0 }}
[state.g]
x    = {{ type = "real", unit = "m", range = [0, 10] }}
y    = {{ type = "real", unit = "m", range = [0, 10] }}
v    = {{ type = "real", unit = "m/s", range = [0, 2] }}
pct  = {{ type = "real", unit = "%", range = [0, 100] }}
q    = {{ type = "real", range = [0, 1] }}
k    = {{ type = "enum", values = ["a", "b"] }}
[constraints.c]
holds = "{expr}"
[behaviours]
go   = {{ requires = ["c"], fallback = "stop" }}
stop = {{ requires = [], terminal = true }}
[policy]
nominal = "go"
"""


def unit_of(expr: str):
    return margin_units(load_text(SPEC.format(expr=expr), "u.toml"))["c"]


@pytest.mark.parametrize("expr, unit", [
    ("g.x >= P.d", "m"),
    ("g.x * g.y >= P.area", "m^2"),
    ("g.x * g.y <= g.x * g.x", "m^2"),            # every leaf says m, but the margin is m^2
    ("g.x / g.v >= 2", "s"),
    ("2 * g.v >= P.s", "m/s"),
    ("g.x + 1 >= 2", "m"),                        # bare numbers take the unit
    ("sqrt(g.x**2 + g.y**2) <= P.d", "m"),
    ("g.pct >= 50", "%"),
    ("g.pct / 100 >= P.frac", "1"),
    ("g.x >= P.d and g.y <= 2 * P.d", "m"),       # an `and` whose parts agree
    ("not (g.v > P.s)", "m/s"),
    ("g.x >= P.d or g.v <= P.s", None),           # parts in different units
    ("g.k == 'a' and g.x >= P.d", None),          # an enum atom's margin is +-1
    ("g.k == 'a'", None),
    ("g.q >= P.bare", None),                      # nothing declares a unit
    ("g.q >= P.d", "m"),                          # one side unknown: the other's unit
    ("g.x >= g.v", None),                         # a mismatch (check reports it)
])
def test_margin_units(expr, unit):
    assert unit_of(expr) == unit


def test_percent_is_dimensionless():
    assert parse_unit("%") == DIMENSIONLESS == parse_unit("1")
    ok = load_text(SPEC.format(expr="g.pct / 100 >= P.frac and g.pct >= g.q"), "u.toml")
    assert unit_mismatches(ok) == []
    bad = load_text(SPEC.format(expr="g.pct >= P.d"), "u.toml")
    assert len(unit_mismatches(bad)) == 1 and "[m]" in unit_mismatches(bad)[0][1]


def test_decide_json_and_table_carry_units(tmp_path, capsys):
    s = tmp_path / "s.json"
    s.write_text(json.dumps(dict(CONSTRUCTION_BASE, **{"human.x": 1.0, "robot.speed": 0.8})))
    assert main(["decide", str(CONSTRUCTION), "--state", str(s), "--json"]) == 0
    c = json.loads(capsys.readouterr().out)["constraints"]
    assert c["proximity"] == {"holds": False, "margin": -0.5, "unit": "m"}
    assert c["follow_speed"]["unit"] == "m/s" and c["visibility"]["unit"] is None
    assert all(set(v) == {"holds", "margin", "unit"} for v in c.values())
    assert main(["decide", str(CONSTRUCTION), "--state", str(s)]) == 0
    table = capsys.readouterr().out
    assert "-0.5 m " in table and "-0.5 m/s" in table


def test_decisions_know_their_units():
    env = Envelope(load_text(SPEC.format(expr="g.x >= P.d"), "u.toml"))
    d = env.decide({"g.x": 0.5, "g.y": 0, "g.v": 0, "g.pct": 0, "g.q": 0, "g.k": "a"})
    assert d.unit("c") == "m" and d.to_json()["constraints"]["c"]["unit"] == "m"
