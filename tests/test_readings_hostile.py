"""Hostile readings fail safe: a number no float64 holds, nesting too deep for the parser,
numpy scalars. The controller treats an unusable reading exactly like a missing one, and
every engine answers on the same values as decide (issue 15, item 5)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from certexplain import Envelope
from certexplain.errors import StateError
from certexplain.loader import load_text
from certexplain.state import Unrepresentable, read_state_file
from certexplain.trace import TraceWriter, open_trace

from conftest import CONSTRUCTION, CONSTRUCTION_BASE as BASE
from hostile import cli

HUGE = {"400 digits": "9" * 400, "4301 digits": "9" * 4301, "negative, 5000 digits": "-" + "7" * 5000}
COMMANDS = [["decide"], ["why"], ["why-not", "--behaviour", "continue"],
            ["what-if", "--set", "human.x=6"], ["counterfactual", "--target", "continue"]]


def raw_state(tmp_path, name: str, literal: str) -> str:
    text = json.dumps(dict(BASE, **{name: 0})).replace(f'"{name}": 0', f'"{name}": {literal}')
    p = tmp_path / "s.json"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("digits", HUGE, ids=list(HUGE))
def test_huge_integer_reading_is_a_bad_reading_like_a_missing_one(tmp_path, digits):
    path = raw_state(tmp_path, "env.visibility", HUGE[digits])
    missing = tmp_path / "missing.json"
    missing.write_text(json.dumps({k: v for k, v in BASE.items() if k != "env.visibility"}))
    expect = cli("decide", CONSTRUCTION, "--state", missing, "--json").json()
    r = cli("decide", CONSTRUCTION, "--state", path, "--json")
    assert r.rc == 0 and not r.traceback, r.err
    d = r.json()
    assert (d["behaviour"], d["active"], d["binding"]) == (expect["behaviour"], expect["active"], expect["binding"])
    assert d["behaviour"] == "pause"
    [e] = d["input_errors"]
    assert e["variable"] == "env.visibility" and "beyond float64" in e["problem"]
    assert "digits" in e["problem"] and len(e["problem"]) < 200          # named, not printed whole


@pytest.mark.parametrize("command", COMMANDS, ids=[c[0] for c in COMMANDS])
def test_every_command_answers_on_a_huge_reading(tmp_path, command):
    path = raw_state(tmp_path, "robot.load", HUGE["4301 digits"])
    r = cli(command[0], CONSTRUCTION, *command[1:], "--state", path, "--json")
    assert r.rc == 0 and not r.traceback, r.err
    json.dumps(r.json())


def test_parser_nesting_bomb_is_bad_input(tmp_path):
    p = tmp_path / "deep.json"
    p.write_text('{"robot.load": ' + "[" * 100_000 + "]" * 100_000 + "}")
    r = cli("why", CONSTRUCTION, "--state", p)
    assert r.clean_error and str(p) in r.err and "nested too deeply" in r.err, r.err


def test_object_nesting_beyond_the_limit_is_bad_input(tmp_path):
    p = tmp_path / "deep.json"
    p.write_text('{"a": ' * 200 + "1" + "}" * 200)
    r = cli("decide", CONSTRUCTION, "--state", p)
    assert r.clean_error and "nested more than" in r.err, r.err


@pytest.mark.parametrize("content, message", [
    (b'{"human.x": "\xff"}', "not UTF-8"),
    (b"{" + b" " * (16 * 2**20) + b"}", "larger than 16 MiB"),
])
def test_files_that_are_not_states(tmp_path, content, message):
    p = tmp_path / "s.json"
    p.write_bytes(content)
    r = cli("decide", CONSTRUCTION, "--state", p)
    assert r.clean_error and message in r.err, r.err


def test_state_naming_a_directory_is_bad_input(tmp_path):
    r = cli("decide", CONSTRUCTION, "--state", tmp_path)
    assert r.clean_error and "cannot read state" in r.err


def test_read_state_file_keeps_unrepresentable_literals(tmp_path, construction):
    s = read_state_file(raw_state(tmp_path, "robot.load", "1" * 5000), construction.spec)
    assert isinstance(s["robot.load"], Unrepresentable)
    assert "5000 digits" in repr(s["robot.load"])


# numpy scalars ----------------------------------------------------------------
NUMPY = {"int64": np.int64, "int32": np.int32, "float32": np.float32, "float64": np.float64,
         "float16": np.float16}


def as_numpy(kind):
    conv = NUMPY[kind]
    s = dict(BASE, **{"human.x": conv(3), "robot.load": conv(200), "human.guiding": np.bool_(False),
                      "human.side": np.str_("front")})
    s["env.visibility"] = np.float32(0.35) if kind.startswith("float") else 0.35
    return s


def answer(a) -> dict:
    """An answer's JSON without its timing statistics."""
    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k != "stats"}
        return [strip(x) for x in v] if isinstance(v, list) else v
    return strip(a.to_json())


def as_python(s):
    return {k: v.item() if isinstance(v, np.generic) else v for k, v in s.items()}


@pytest.mark.parametrize("kind", NUMPY)
def test_engines_answer_numpy_readings_as_the_values_they_hold(construction, kind):
    s = as_numpy(kind)
    p = as_python(s)
    env = construction
    assert answer(env.decide(s)) == answer(env.decide(p))
    assert answer(env.why(s)) == answer(env.why(p))
    assert answer(env.why_not(s, "continue")) == answer(env.why_not(p, "continue"))
    assert (answer(env.what_if(s, ["human.x=2"], target="continue"))
            == answer(env.what_if(p, ["human.x=2"], target="continue")))
    assert (answer(env.counterfactual(s, "manual_follow", metric="l0"))
            == answer(env.counterfactual(p, "manual_follow", metric="l0")))


INT_SPEC = """
[envelope]
id = "int-square"
version = "1"
[state.r]
n = { type = "real", range = [0, 1000000000000] }
[constraints.small]
holds = "r.n * r.n <= 1e20"
[behaviours]
go = { requires = ["small"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "go"
"""


def test_numpy_integer_arithmetic_cannot_wrap_around():
    """(2e10)**2 = 4e20 > 1e20, but in int64 it wraps to 3.1e19: a numpy reading must be
    computed as the number it holds, never in the reading's own type."""
    env = Envelope(load_text(INT_SPEC))
    assert env.decide({"r.n": 20_000_000_000}).behaviour == "stop"
    with np.errstate(over="raise"):
        assert env.decide({"r.n": np.int64(20_000_000_000)}).behaviour == "stop"
    assert env.margins({"r.n": np.int64(20_000_000_000)})["small"] == pytest.approx(-3e20)


def test_integer_arithmetic_beyond_2_53_is_refused_at_load():
    """As ints, n * n over [0, 1e12] leaves the range float64 holds exactly: the loader says
    so, naming the constraint, rather than letting the controller and numpy part ways."""
    from certexplain import SpecError
    with pytest.raises(SpecError, match=r"constraints.small.*2\*\*53"):
        load_text(INT_SPEC.replace('type = "real"', 'type = "int"'), "int.toml")


def test_float32_readings_are_read_in_float64(construction):
    d = construction.decide(dict(BASE, **{"env.visibility": np.float32(0.6)}))
    assert d.state["env.visibility"] == float(np.float32(0.6)) and type(d.state["env.visibility"]) is float
    assert float(np.float32(0.6)) > 0.6 and d.behaviour == "continue"
    below = np.nextafter(np.float32(0.4), np.float32(0))
    d = construction.decide(dict(BASE, **{"env.visibility": below}))
    assert float(below) < 0.4 and d.behaviour == "pause"


def test_unusable_readings_are_recorded_and_read_back(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    with TraceWriter(p, construction) as w:
        w.append(construction.decide(dict(BASE, **{"env.visibility": 10**400})), t=0.0)
        w.append(construction.decide(dict(BASE, **{"env.visibility": Unrepresentable("9" * 5000)})), t=1.0)
    a, b = open_trace(p, construction).records()
    assert a["behaviour"] == b["behaviour"] == "pause"
    assert "digits" in a["state"]["env.visibility"] and "digits" in b["state"]["env.visibility"]


def test_not_a_state_is_still_refused(construction):
    with pytest.raises(StateError, match="names no variable"):
        construction.decide({"human.x": 1, "nope": np.float32(1)})
