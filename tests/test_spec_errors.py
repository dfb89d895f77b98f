"""Every kind of spec problem is a SpecError naming file, place and offending text."""
from __future__ import annotations

import pytest

import certexplain
from certexplain import SpecError
from certexplain.loader import load_text

BASE = """
[envelope]
id = "t"
version = "1"

[parameters]
d = { value = 1.5, unit = "m", range = [1, 2] }

[state.human]
x = { type = "real", range = [0, 10], actionable = true }
side = { type = "enum", values = ["left", "right"] }

[define]
sep = "human.x * 2"

[constraints.near]
holds = "sep >= P.d"
says = "keep {P.d} m (now {sep:.1f})"

[behaviours]
go = { requires = ["near"], fallback = "stop" }
stop = { requires = [], terminal = true }

[policy]
nominal = "go"
"""


def load(old: str, new: str):
    assert old in BASE
    return load_text(BASE.replace(old, new, 1), "t.toml")


def test_base_loads():
    spec = load("", "")
    assert list(spec.constraints) == ["near"]


CASES = [
    ("syntax", 'sep >= P.d"', 'sep >= (P.d"', "syntax error", "17"),
    ("unknown variable", 'sep >= P.d"', 'human.y >= P.d"', "unknown variable `human.y`", "17"),
    ("unknown parameter", 'sep >= P.d"', 'sep >= P.q"', "unknown parameter `P.q`", "17"),
    ("unknown define", 'sep >= P.d"', 'spe >= P.d"', "unknown name `spe`", "17"),
    ("unknown constraint", 'requires = ["near"]', 'requires = ["nearr"]', "unknown constraint 'nearr'", "21"),
    ("type error order enum", 'sep >= P.d"', 'human.side >= 1"', "only numbers can be ordered", "17"),
    ("type error not bool", 'sep >= P.d"', 'not human.x"', "expected a condition", "17"),
    ("type error arith on enum", 'sep >= P.d"', 'human.side + 1 > 0"', "expected a number", "17"),
    ("enum literal", 'sep >= P.d"', "human.side == 'up'\"", "'up' is not a value of human.side", "17"),
    ("duplicate key", 'says = "keep', 'holds = "sep > 1"\nsays = "keep', "Cannot overwrite a value", "18"),
    ("dangling fallback", 'fallback = "stop"', 'fallback = "stp"', "'stp', which is no behaviour", "21"),
    ("parameter out of range", "value = 1.5", "value = 2.5", "outside its declared range", "7"),
    ("self-referring definition", '"human.x * 2"', '"sep * 2"', "definition refers to itself", "14"),
    ("template", "{P.d} m", "{P.e} m", "template names {P.e}", "18"),
    ("not a condition", 'sep >= P.d"', 'sep"', "holds must be a condition", "17"),
    ("real exponent", 'sep >= P.d"', 'sep ** 0.5 > 1"', "exponents must be integer literals", "17"),
    ("unknown key", "actionable = true", "actionble = true", "unknown key 'actionble'", "10"),
    ("missing range", 'range = [0, 10], ', "", "needs a range", "10"),
    ("bad type", 'type = "real"', 'type = "float"', "type must be one of", "10"),
    ("nominal", 'nominal = "go"', 'nominal = "run"', "[policy].nominal must name a behaviour", "25"),
    ("two terminals", "fallback = \"stop\" }", "terminal = true }", "exactly one behaviour must be terminal", None),
    ("unknown section", "[policy]", "[polcy]", "unknown section [polcy]", None),
    ("lambda", 'sep >= P.d"', '(lambda: 1)() > 0"', "not allowed", "17"),
    ("attribute chain", 'sep >= P.d"', 'human.x.real > 0"', "only `group.variable`", "17"),
    ("keyword arg", 'sep >= P.d"', 'max(sep, 1, key=1) > 0"', "keyword arguments", "17"),
    ("infinite literal", 'sep >= P.d"', 'sep >= 1e400"', "not a finite float64", "17"),
    ("subscript", 'sep >= P.d"', 'human[0] > 0"', "not part of the envelope language", "17"),
]


@pytest.mark.parametrize("name,old,new,message,line", CASES, ids=[c[0] for c in CASES])
def test_spec_error(name, old, new, message, line):
    with pytest.raises(SpecError) as e:
        load(old, new)
    text = str(e.value)
    assert text.startswith("t.toml"), text
    assert message in text, text
    if line is not None:
        assert text.startswith(f"t.toml:{line}"), text


def test_error_names_the_subexpression():
    with pytest.raises(SpecError) as e:
        load('sep >= P.d"', "sep >= 1 and human.side == 'up'\"")
    assert e.value.expr == "'up'"
    assert e.value.where == "[constraints.near] holds"


def test_define_cycle_through_two_names():
    with pytest.raises(SpecError, match=r"sep -> other -> sep|other -> sep -> other"):
        load('sep = "human.x * 2"', 'sep = "other * 2"\nother = "sep + 1"')


def test_import_is_rejected_and_nothing_runs(tmp_path):
    marker = tmp_path / "pwned"
    for evil, why in [(f'__import__("os").system("touch {marker}") > 0', "not allowed"),
                      (f'eval("open(\\"{marker}\\", \\"w\\")") > 0', "call to `eval` is not allowed"),
                      ("human.x.__class__ == 1", "only `group.variable`")]:
        with pytest.raises(SpecError, match=why):
            load('holds = "sep >= P.d"', f"holds = '{evil}'")
        assert not marker.exists()


def test_file_errors(tmp_path):
    with pytest.raises(SpecError, match="cannot read spec"):
        certexplain.load(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[envelope\nid=1")
    with pytest.raises(SpecError, match=r"bad.toml:1:\d+: TOML syntax"):
        certexplain.load(bad)


def test_lenient_load_records_structural_faults():
    spec = load_text(BASE.replace('fallback = "stop"', 'fallback = "stp"'), "t.toml", lenient=True)
    assert [p.check for p in spec.problems] == ["fallback_dangling"]
    spec = load_text(BASE.replace("value = 1.5", "value = 2.5"), "t.toml", lenient=True)
    assert [p.check for p in spec.problems] == ["parameter_out_of_range"]
