"""What-ifs the dialogue refuses instead of guessing: positions from unusable readings,
values outside a variable's declared range, fractions for integers, the certified
parameters P; and a why-not about a behaviour the envelope does not have."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from certexplain.dialogue import Session, StateTimeline
from certexplain.errors import QueryError
from conftest import CONSTRUCTION, CONSTRUCTION_BASE

BAD_READINGS = {
    "null": ({"human.x": None}, "human.x", "missing"),
    "string": ({"human.x": "abc"}, "human.x", "expected a number"),
    "nan": ({"human.x": float("nan")}, "human.x", ""),
    "robot-missing": ({"robot.x": ...}, "robot.x", "missing"),
}


def _state(change: dict) -> dict:
    s = dict(CONSTRUCTION_BASE)
    for k, v in change.items():
        if v is ...:
            del s[k]
        else:
            s[k] = v
    return s


def _write(tmp_path, state) -> str:
    p = tmp_path / "s.json"
    p.write_text(json.dumps(state))          # NaN is written as the JSON extension NaN
    return str(p)


def cli(*args, stdin=None):
    return subprocess.run([sys.executable, "-m", "certexplain.cli", *args], capture_output=True,
                          text=True, input=stdin, timeout=120)


def session(env, state=None, role="worker"):
    return Session(env, StateTimeline(env, state or CONSTRUCTION_BASE), role=role)


# 1. unusable readings -------------------------------------------------------------
@pytest.mark.parametrize("case", sorted(BAD_READINGS))
@pytest.mark.parametrize("question", ["what if I step back 2 m?", "what if I were 3 m away?",
                                      "what if the distance were 3 m?"])
def test_ask_what_if_on_a_bad_position_reading(tmp_path, case, question):
    change, var, problem = BAD_READINGS[case]
    r = cli("ask", str(CONSTRUCTION), "--state", _write(tmp_path, _state(change)), question, "--json")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    out = json.loads(r.stdout)
    assert out["intent"] == "what_if" and "changes" not in out       # no position is guessed
    assert out["refused"]["kind"] == "reading"
    assert [b["variable"] for b in out["refused"]["readings"]] == [var]
    assert problem in out["answer"] and "unusable" in out["answer"]
    assert "never guess" in out["answer"]
    assert var in out["grounding"]["facts"]


def test_engineer_names_the_bad_reading(tmp_path):
    r = cli("ask", str(CONSTRUCTION), "--state", _write(tmp_path, _state({"robot.x": ...})),
            "what if I step back 2 m?", "--role", "engineer")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert "robot.x is unusable (missing)" in r.stdout


def test_chat_survives_a_what_if_on_a_bad_reading(tmp_path):
    r = cli("chat", str(CONSTRUCTION), "--state", _write(tmp_path, _state({"human.x": None})),
            stdin="what if I step back 2 m?\nwhat if I were 3 m away?\nwhy did you stop?\n:quit\n")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    turns = [l for l in r.stdout.splitlines() if l.startswith("robot> ")]
    assert len(turns) == 3
    assert all("unusable (missing)" in t for t in turns)


def test_an_unexpected_error_is_one_failed_turn(construction, monkeypatch):
    from certexplain.dialogue import answer
    s = session(construction)

    def broken(*a, **k):
        raise TypeError("boom")
    monkeypatch.setattr(answer, "status", broken)
    with pytest.raises(QueryError, match="could not answer.*TypeError: boom"):
        s.ask("what are you doing?")
    monkeypatch.undo()
    assert s.ask("why did you keep going?").intent == "why"          # the session goes on


# 2. values are refused, not guessed -------------------------------------------------
@pytest.mark.parametrize("role", ["worker", "engineer"])
def test_out_of_range_value_is_refused_naming_the_range(construction, role):
    s = session(construction, role=role)
    for q, value in (("what if visibility were 1.5?", "1.5"), ("what if visibility were 70?", "70"),
                     ("what if speed = 5", "5")):
        a = s.ask(q)
        assert a.intent == "what_if" and "changes" not in a.to_json(), (q, a.text)
        assert a.content["refused"]["kind"] == "range"
        assert value in a.text and "0.01" not in a.text and "0.015" not in a.text
        assert ("0 to 1" in a.text or "0 to 2" in a.text) if role == "worker" else "[0, " in a.text
    assert s.memory.steps == []                                      # nothing hypothetical kept


def test_percent_only_when_written(construction):
    s = session(construction)
    a = s.ask("what if visibility were 70%?")
    assert a.content["changes"] == {"env.visibility": {"from": 0.9, "to": 0.7}}
    a = s.ask("what if visibility were 0.5?")
    assert a.content["changes"] == {"env.visibility": {"from": 0.9, "to": 0.5}}


def test_negative_distance_is_refused(construction):
    a = session(construction).ask("what if the distance were -2 m?")
    assert a.content["refused"]["kind"] == "range" and "negative" in a.text


INT_SPEC = """
[envelope]
id = "counter"
version = "1.0.0"

[parameters]
n_max = { value = 3, doc = "most people allowed in the cell" }

[state.cell]
people = { type = "int", range = [0, 10], actionable = true, doc = "people in the cell" }

[constraints.crowd]
holds = "cell.people <= P.n_max"
says  = "at most {P.n_max} people in the cell"

[behaviours]
run  = { requires = ["crowd"], fallback = "halt" }
halt = { requires = [], terminal = true }

[policy]
nominal = "run"
"""


def test_int_variable_refuses_a_fraction(tmp_path):
    import certexplain
    p = tmp_path / "counter.toml"
    p.write_text(INT_SPEC)
    env = certexplain.load(p)
    s = Session(env, StateTimeline(env, {"cell.people": 2}))
    a = s.ask("what if people = 2.6?")
    assert a.content["refused"]["kind"] == "integer" and "2.6" in a.text and "whole number" in a.text
    a = s.ask("what if people = 5?")
    assert a.content["changes"] == {"cell.people": {"from": 2, "to": 5}}
    assert a.content["hypothetical_behaviour"] == "halt"
    a = s.ask("what if people = 11?")
    assert a.content["refused"]["kind"] == "range"


# 3. the certified parameters are never changed --------------------------------------
@pytest.mark.parametrize("role", ["worker", "engineer"])
@pytest.mark.parametrize("q", ["what if the minimum separation were 0.1 m?", "what if P.d_min were 1?",
                               "what if d_min = 1", "suppose the minimum distance was 1 m"])
def test_parameter_what_if_is_refused(construction, role, q):
    s = session(construction, role=role)
    a = s.ask(q)
    assert a.intent == "what_if" and "changes" not in a.to_json(), a.text
    assert a.content["refused"]["kind"] == "parameter"
    assert a.content["refused"]["parameters"] == ["P.d_min"]
    assert "P.d_min" in a.text and "certified" in a.text and "never changes" in a.text
    assert a.facts == {"P.d_min": 1.5} and a.constraints == ["proximity", "crew_proximity"]
    assert s.memory.steps == []


def test_threshold_what_if_names_the_parameters(construction):
    a = session(construction).ask("what if the visibility threshold were 0.5?")
    assert a.content["refused"]["kind"] == "parameter"
    assert {"P.v_min", "P.v_slow"} <= set(a.content["refused"]["parameters"])


@pytest.mark.parametrize("q,x", [("what if I were 0.1 m away", 0.1), ("what if I step back 2 m?", 6.0),
                                 ("what if the distance were 3 m?", 3.0), ("what if I stand 2 m away", 2.0)])
def test_moving_the_worker_still_works(construction, q, x):
    a = session(construction).ask(q)
    assert "refused" not in a.content, a.text
    assert a.content["changes"]["human.x"]["to"] == pytest.approx(x)


# 4. why not <a behaviour the envelope does not have> ----------------------------------
@pytest.mark.parametrize("q", ["why not fly?", "why can't you fly?", "why didn't you dance?"])
def test_why_not_an_unknown_behaviour_asks_which(construction, q):
    a = session(construction).ask(q)
    assert a.intent == "clarify", a.text
    assert a.content["options"] == list(construction.spec.behaviours)
    assert q.split()[-1].rstrip("?") in a.text
    assert "manual-follow" in a.text and "slow down" in a.text
    assert a.to_json()["options"] == list(construction.spec.behaviours)


@pytest.mark.parametrize("q,b", [("why not?", "continue"), ("why not continue?", "continue"),
                                 ("why not manual mode?", "manual_follow"), ("Why can't we go faster?", "continue")])
def test_why_not_known_behaviours_unchanged(construction, q, b):
    a = session(construction, _state({"env.visibility": 0.35})).ask(q)
    assert a.intent == "why_not" and a.content["behaviour_asked"] == b, a.text


def test_a_move_off_the_map_is_refused(construction):
    a = session(construction).ask("what if I step back 40 m?")
    assert a.intent == "what_if" and a.content["refused"]["kind"] == "range"
    assert a.content["refused"]["range"] == [-30, 30] and "-30 to 30" in a.text
