"""A second, very different envelope: the palletizing cell (light curtains, door interlock,
area scanner, teach pendant; `says` written as statements and bare conditions; bool, enum and
numeric entity facts). Its scenario's conversation turn by turn, then the same trace asked
again from the recording, and its map."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import certexplain
from certexplain.dialogue import Session, TraceTimeline, load_scenario, simulate
from dialogue_checks import problems

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "palletizing.toml"
SCENARIO = ROOT / "scenarios" / "palletizing_shift.toml"
STATEMENTS = ("both pallet light curtains must be clear", "the cell door must be closed",
              "the operator holding the pendant", "the pendant's mode key", "nobody may be")


@pytest.fixture(scope="module")
def env():
    return certexplain.load(SPEC)


@pytest.fixture(scope="module")
def run(env, tmp_path_factory):
    trace = tmp_path_factory.mktemp("pallet") / "shift.jsonl"
    return simulate(env, load_scenario(SCENARIO), trace), trace


@pytest.fixture(scope="module")
def turns(run):
    result, _ = run
    out = {}
    for t in result.turns:
        out.setdefault(t.said, []).append(t)
    return out


def test_the_shift_follows_the_story(run):
    result, _ = run
    assert [(c["t"], c["behaviour"]) for c in result.changes] == [
        (0.0, "palletizing"), (9.5, "reduced_speed"), (11.0, "safe_stop"), (22.0, "palletizing"),
        (30.0, "safe_stop"), (35.0, "teach")]
    assert len(result.turns) == 16


def test_every_answer_is_one_clean_sentence(run):
    result, _ = run
    for t in result.turns:
        assert not problems(t.answer.text, statements=STATEMENTS), (t.said, t.answer.text)
        assert "unanswered" not in t.answer.content, t.said


def test_curtain_turns(turns):
    stop = turns["Why did you stop?"][0].answer
    assert (stop.intent, stop.behaviour, stop.constraints) == ("why", "safe_stop", ["curtains"])
    assert stop.facts["cell.outfeed_clear"] is False and stop.facts["cell.infeed_clear"] is True
    assert stop.text == ("I made a safe stop because both pallet light curtains must be clear, "
                         "due to the interrupted outfeed light curtain.")

    infeed = turns["Was it the infeed curtain?"][0].answer
    assert infeed.intent == "clarify" and infeed.content["verdict"] == "no"
    assert infeed.text == "No: the infeed light curtain is clear; it was the interrupted outfeed light curtain."

    outfeed = turns["Was it the outfeed curtain?"][0].answer
    assert outfeed.content["verdict"] == "yes" and outfeed.facts == {"cell.outfeed_clear": False}
    assert outfeed.text == "Yes: the interrupted outfeed light curtain is why I made a safe stop."


def test_status_from_the_lexicon(turns):
    far = turns["How far am I?"][0].answer
    assert far.intent == "status" and far.content["asked"] == ["reach"]
    assert far.facts["reach"] == pytest.approx(1.562, abs=1e-3)
    assert far.text == "At t = 15 s, your distance is 1.56 m."
    fast = turns["How fast are you going?"][0].answer
    assert fast.content["asked"] == ["robot.speed"] and fast.text == "At t = 36 s, my speed is 0.2 m/s."
    override = turns["What is the override?"][0].answer
    assert override.text == "At t = 37 s, the speed override is 25 %."          # a % value, no "1"
    doing = turns["What are you doing?"][0].answer
    assert doing.text == "At t = 38 s I am in teach mode, as you asked."


def test_bool_entity_what_if(turns):
    a = turns["What if the outfeed curtain is clear?"][0].answer
    assert a.intent == "what_if"
    assert a.content["changes"] == {"cell.outfeed_clear": {"from": False, "to": True}}
    assert a.content["hypothetical_behaviour"] == "reduced_speed"
    assert a.text.startswith("If the outfeed light curtain is clear, I would switch from safe stop to reduced speed")


def test_why_not_names_the_statement_and_the_threshold(turns):
    a = turns["Why can't you keep palletizing?"][0].answer
    assert a.intent == "why_not" and a.content["behaviour_asked"] == "palletizing"
    assert a.constraints == ["curtains", "warning_field"]
    assert "both pallet light curtains must be clear" in a.text
    assert "(1.56 m; it must be at least 2 m)" in a.text


def test_composed_what_if_and_do_it_says_what_differs(turns):
    back = turns["What if I step back 1 m?"][0].answer
    assert back.content["hypothetical_behaviour"] == "safe_stop" and "2.56 m away" in back.text
    both = turns["And if the outfeed curtain is clear too?"][0].answer
    assert set(both.content["changes"]) == {"operator.x", "operator.y", "cell.outfeed_clear"}
    assert both.content["hypothetical_behaviour"] == "palletizing" and both.content["feasible"]
    go = turns["Do it."][0]
    assert go.t == 20 and go.answer.intent == "command" and go.answer.request == "palletizing"
    assert not go.answer.content["accepted"] and go.behaviour == "safe_stop"
    differs = go.answer.content["differs"]
    assert set(differs) == {"operator.x", "operator.y", "cell.outfeed_clear"}
    assert differs["cell.outfeed_clear"] == {"what_if": True, "now": False}
    assert ("in the what-if you were 2.56 m away and the outfeed light curtain is clear, but now you are "
            "1.56 m away and the outfeed light curtain is interrupted") in go.answer.text


def test_teach_turns(turns):
    why = turns["Why did you stop?"][1].answer
    assert why.t == 31 and why.constraints == ["automatic"]
    assert why.text == "I made a safe stop because the pendant's mode key must be at automatic."
    wn = turns["Why didn't you switch to teach mode?"][0].answer
    assert wn.content["behaviour_asked"] == "teach" and wn.constraints == ["enabling", "teach_override"]
    assert "(100 %; it must be at most 30 %)" in wn.text
    hold = turns["What if I hold the enabling switch?"][0].answer
    assert hold.content["target"] == "teach" and hold.content["feasible"]
    assert hold.content["counterfactual"]["changes"]["pendant.override"]["to"] <= 30
    assert hold.text.startswith("If the speed override is at most 30 % in teach mode (it is 100 %), "
                                "I can switch to teach mode, as long as the pendant's mode key is at teach")
    go = turns["Do it."][1]
    assert go.t == 35 and go.answer.content["accepted"] and go.behaviour == "teach"
    assert go.answer.text.startswith("Switching to teach mode; please make sure that the pendant's mode key is at teach")


def test_the_recorded_trace_answers_the_same(run, env):
    _, trace = run
    s = Session(env, TraceTimeline(trace, env), t=16, cores=True)
    a = s.ask("what if the outfeed curtain is clear?")
    assert a.content["hypothetical_behaviour"] == "reduced_speed"
    a = s.ask("why can't you keep palletizing?")
    assert a.result.fixable is True and "but that can change" in a.text
    a = s.ask("was it a full pallet?")                   # a numeric entity fact (layers = 12)
    assert a.content["verdict"] == "no" and a.facts == {"cell.layers": 9}
    assert a.text == "No: the layers are 9; it was the interrupted outfeed light curtain."
    a = s.ask("what if the key is at teach?")            # an enum value that is also a behaviour's word
    assert a.content["changes"] == {"pendant.mode": {"from": "automatic", "to": "teach"}}
    assert a.content["target"] == "teach"
    a = s.ask("what if a full pallet is there?")         # a numeric fact set ...
    assert a.content["changes"] == {"cell.layers": {"from": 9, "to": 12}}
    assert a.text.startswith("If the layers are 12, I would stay in safe stop mode")
    a = s.ask("what if the full pallet is gone?")        # ... but never guessed away
    assert a.content["refused"]["kind"] == "entity" and "say which (a number)" in a.text
    a = s.ask("what if the door is open?")               # a bool variable said in its own words
    assert a.content["changes"] == {"cell.door_locked": {"from": True, "to": False}}
    assert "the cell door is open" in a.text
    e = Session(env, TraceTimeline(trace, env), t=16, role="engineer").ask("why did you stop?")
    assert "curtains: cell.infeed_clear and cell.outfeed_clear -> VIOLATED" in e.text
    assert "cell.outfeed_clear=false" in e.text and "False" not in e.text


def test_map_of_the_cell(run, tmp_path):
    _, trace = run
    out = tmp_path / "cell.png"
    r = subprocess.run([sys.executable, "-m", "certexplain.cli", "plot", str(trace), "--out", str(out),
                        "--spec", str(SPEC), "--at", "15", "--map", "--target", "palletizing", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["heading"] == pytest.approx(-50.0)           # keyframed -60 at t = 10, 0 at t = 40
    assert info["points"]["operator"]["distance"] == pytest.approx(1.562, abs=1e-3)
    assert info["counterfactual"]["status"] in ("optimal", "feasible")
    assert out.stat().st_size > 20_000
