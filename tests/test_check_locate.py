"""Every `check` finding carries `location: "FILE:LINE:COL"` of its subject's declaration,
in either TOML style (a table of its own, or a key of its section)."""
from __future__ import annotations

import re

import pytest

import certexplain
from certexplain.envelope import Envelope
from certexplain.loader import load_text
from certexplain.verify.check import check
from conftest import COBOT, SPECS, slow_heavy

FAULTY = """[envelope]
id = "faulty"
version = "0"

[parameters]
a = { value = 1.0, unit = "m" }
b = { value = 3.0, unit = "m" }
s = { value = 1.5, unit = "m/s", range = [0, 1] }

[state.g]
x = { type = "real", unit = "m", range = [0, 10] }
v = { type = "real", unit = "m/s", range = [0, 2] }

[define]
mixed = "g.x + g.v"

[constraints]
near = { holds = "g.x <= P.a" }
far = { holds = "g.x >= P.b" }

[constraints.nearish]
holds = "g.x <= 2 * P.a"

[constraints.never]
holds = "g.x > 10"

[constraints.spare]
holds = "mixed >= 0"

[behaviours]
both = { requires = ["near", "far"], fallback = "stop" }
lost = { requires = ["never"], fallback = "nowhere" }
stop = { requires = [], terminal = true }

[behaviours.go]
requires = ["near",
            "nearish"]
fallback = "stop"

[policy]
nominal = "go"

[[assumptions]]
id = "fine"
holds = "P.a <= P.b"

[[assumptions]]
id = "near-inside-far"
holds = "P.b <= P.a"

[[properties]]
id = "wrong"
claim = "implies(g.x <= P.a, decision == 'both')"
"""


def at(text: str, line_text: str, needle: str | None = None) -> str:
    """FILE:LINE:COL of the line that is exactly line_text (col of needle, else its first character)."""
    lines = text.splitlines()
    i = lines.index(line_text)
    col = lines[i].index(needle) if needle else len(lines[i]) - len(lines[i].lstrip())
    return f"faulty.toml:{i + 1}:{col + 1}"


def test_each_subject_kind_is_located_where_it_is_declared():
    env = Envelope(load_text(FAULTY, "faulty.toml", lenient=True))
    got = {(f.check, f.subject): f.location for f in check(env).findings}
    expected = {
        ("parameter_out_of_range", "s"): at(FAULTY, 's = { value = 1.5, unit = "m/s", range = [0, 1] }'),
        ("unit_mismatch", "mixed"): at(FAULTY, 'mixed = "g.x + g.v"'),
        ("unsatisfiable_constraint", "never"): at(FAULTY, "[constraints.never]"),
        ("unused_constraint", "spare"): at(FAULTY, "[constraints.spare]"),
        ("unreachable_behaviour", "both"): at(FAULTY, 'both = { requires = ["near", "far"], fallback = "stop" }'),
        ("fallback_dangling", "lost"): at(FAULTY, 'lost = { requires = ["never"], fallback = "nowhere" }'),
        ("redundant_requirement", "go.nearish"): at(FAULTY, '            "nearish"]', '"nearish"'),
        ("assumption_violated", "near-inside-far"): at(FAULTY, 'id = "near-inside-far"'),
        ("property_violated", "wrong"): at(FAULTY, 'id = "wrong"'),
    }
    for key, loc in expected.items():
        assert got.get(key) == loc, (key, got.get(key), loc)
    assert ("vacuous_constraint", "spare") in got            # a key-style subject elsewhere too


def test_a_constraint_written_as_a_key_of_its_section():
    env = Envelope(load_text(FAULTY.replace('far = { holds = "g.x >= P.b" }', 'far = { holds = "g.x >= 11" }'),
                             "faulty.toml", lenient=True))
    (f,) = [f for f in check(env).findings if f.check == "unsatisfiable_constraint" and f.subject == "far"]
    assert f.location == at(FAULTY, 'far = { holds = "g.x >= P.b" }')
    assert f.to_json()["location"] == f.location


LOCATION = re.compile(r"^(?P<file>.+):(?P<line>\d+):(?P<col>\d+)$")


@pytest.mark.parametrize("path", slow_heavy(sorted(SPECS.glob("*.toml"))) + [COBOT])
def test_every_finding_of_the_shipped_envelopes_is_located(path):
    env = certexplain.load(path, lenient=True)
    r = check(env, timeout_ms=1)          # inconclusive findings too: located by what they stand for
    text = path.read_text().splitlines()
    for f in r.findings + check(env).findings:
        m = LOCATION.match(f.location)
        assert m and m["file"] == str(path), f.location
        line = text[int(m["line"]) - 1]
        name = f.subject.split(".")[0]
        assert name in line or f'"{f.subject}"' in line, (f.check, f.subject, line)


def test_the_text_report_leads_with_the_location():
    env = Envelope(load_text(FAULTY, "faulty.toml", lenient=True))
    out = check(env).text()
    assert f"\n{at(FAULTY, '[constraints.never]')}: error: unsatisfiable_constraint: never" in out
