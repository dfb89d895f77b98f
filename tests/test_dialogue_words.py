"""Words in and out: numbers in scientific notation, verb forms, `says` styles and the frames
built from them, whose a reading is, units, and behaviour names for an envelope with no
lexicon."""
from __future__ import annotations

import math

import pytest

import certexplain
from certexplain.dialogue import Session, StateTimeline, lexicon_of, understand
from certexplain.dialogue.grammar import Clause, detect_style, indicative, num, past
from certexplain.dialogue.voice import Voice
from certexplain.dialogue.words import quantities, tokens
from certexplain.loader import load_text
from conftest import CONSTRUCTION_BASE
from dialogue_checks import problems


# numbers ---------------------------------------------------------------------------
@pytest.mark.parametrize("text,value,unit", [
    ("1e-3", 0.001, None), ("3e1", 30.0, None), ("2.5E+2 m", 250.0, "m"), ("1e308 m", 1e308, "m"),
    ("-2e1", -20.0, None), (".5", 0.5, None), ("150 cm", 1.5, "m"), ("2m", 2.0, "m"), ("70%", 0.7, "%"),
])
def test_numbers_are_read_whole(text, value, unit):
    (q,) = quantities(tokens(text))
    assert (q.value, q.unit) == (pytest.approx(value), unit)


def test_an_overflowing_number_is_infinite_not_one():
    (q,) = quantities(tokens("1e999 m"))
    assert math.isinf(q.value)


def session(env, state=None, role="worker"):
    return Session(env, StateTimeline(env, state or CONSTRUCTION_BASE), role=role)


def test_scientific_notation_in_what_ifs(construction):
    s = session(construction)
    a = s.ask("what if visibility were 1e-3?")
    assert a.content["changes"] == {"env.visibility": {"from": 0.9, "to": 0.001}}
    assert "0.001" in a.text
    a = s.ask("what if x = 3e1")
    assert a.content["changes"]["human.x"]["to"] == 30.0
    a = s.ask("what if I step back 1e308 m?")                    # refused, never read as 1 m
    assert a.content["refused"]["kind"] == "range" and "changes" not in a.content
    assert "1e+308" in a.text or "8.4" in a.text and "-30 to 30" in a.text
    assert len(a.text) < 300                                      # no 309-digit number printed
    a = s.ask("what if I step back 1e999 m?")                     # overflow: refused as not finite
    assert a.content["refused"]["kind"] == "number" and "too large" in a.text
    assert s.ask("why did you keep going at t = 0e0?").t == 0


# verbs and styles -----------------------------------------------------------------------
@pytest.mark.parametrize("verb,said", [("stop", "stopped"), ("slow down", "slowed down"), ("teach", "taught"),
                                       ("keep going", "kept going"), ("carry on", "carried on"),
                                       ("switch to safe stop", "switched to safe stop"), ("pause", "paused"),
                                       ("wait", "waited"), ("plan", "planned"), ("fix", "fixed")])
def test_past_tense(verb, said):
    assert past(verb) == said


@pytest.mark.parametrize("says,style", [
    ("keep {P.d_min} m between us (you are {separation:.1f} m away)", "instruction"),
    ("stay within 1 m on my right side", "instruction"), ("do not enter the cell", "instruction"),
    ("please hold the switch", "instruction"), ("close the door", "instruction"),
    ("both pallet light curtains must be clear", "statement"), ("you must be guiding me", "statement"),
    ("my visibility confidence must be at least 0.6 (it is 0.5)", "statement"),
    ("nobody may be within 2 m of the arm", "statement"), ("I must still see you", "statement"),
    ("effective speed at most 0.25 m/s (it is 0.4)", "condition"), ("door interlock closed", "condition"),
    ("load closed", "condition"),
])
def test_says_styles_are_detected(says, style):
    assert detect_style(says) == style


def test_a_verb_that_names_a_reading_is_not_an_order():
    assert detect_style("light clear") == "condition"                         # not a known verb
    assert detect_style("lift clear") == "instruction"
    assert detect_style("lift clear", frozenset({"lift"})) == "condition"       # "lift" is a variable here


@pytest.mark.parametrize("style,head,reason,condition", [
    ("instruction", "keep 1.5 m between us", "I need you to keep 1.5 m between us", "you keep 1.5 m between us"),
    ("instruction", "do not enter the cell", "I need you not to enter the cell", "you do not enter the cell"),
    ("instruction", "be within 1 m", "I need you to be within 1 m", "you are within 1 m"),
    ("statement", "both curtains must be clear", "both curtains must be clear", "both curtains are clear"),
    ("statement", "the operator must hold the key", "the operator must hold the key", "the operator holds the key"),
    ("statement", "nobody may enter", "nobody may enter", '"nobody may enter" holds'),
    ("condition", "effective speed at most 0.25 m/s", "effective speed at most 0.25 m/s is required",
     "the effective speed is at most 0.25 m/s"),
])
def test_clause_frames(style, head, reason, condition):
    c = Clause(style, head)
    assert (c.reason(), c.condition()) == (reason, condition)


def test_indicative_agrees_with_its_subject():
    assert indicative("I must still see you") == "I still see you"
    assert indicative("the robot must not move") == "the robot does not move"
    assert indicative("the gates must stay shut") == "the gates stay shut"
    assert indicative("nobody may move") is None


def test_numbers_in_words():
    assert [num(x) for x in (True, False, 0.35, 1.5, 1e308, 0.001, 12, float("inf"))] == \
        ["yes", "no", "0.35", "1.5", "1e+308", "0.001", "12", "infinity"]


# an envelope written without a lexicon, with groups that are not human / robot -----------
BARE = """
[envelope]
id = "bare-cell"
version = "0.1.0"

[parameters]
gap = { value = 0.5, unit = "m", doc = "clearance to the gate" }
most = { value = 80, unit = "1", doc = "highest fill level" }

[state.operator]
dist  = { type = "real", unit = "m", range = [0, 10], actionable = true }
badge = { type = "bool", actionable = true, doc = "the operator is wearing a badge" }

[state.station]
fill  = { type = "real", unit = "1", range = [0, 100] }
gate  = { type = "enum", values = ["open", "closed"] }

[constraints.clearance]
holds = "operator.dist >= P.gap"
says  = "the operator must stay {P.gap} m from the gate (now {operator.dist} m)"

[constraints.badge_on]
holds = "operator.badge"
says  = "wear your badge"

[constraints.not_full]
holds = "station.fill <= P.most"
says  = "fill level at most {P.most} (it is {station.fill})"

[constraints.gate_closed]
holds = "station.gate == 'closed'"

[behaviours]
palletizing = { requires = ["clearance", "badge_on", "not_full", "gate_closed"], fallback = "safe_stop" }
teach       = { requires = ["badge_on"], fallback = "safe_stop" }
safe_stop   = { requires = [], terminal = true }

[policy]
nominal = "palletizing"
"""


@pytest.fixture(scope="module")
def bare():
    return certexplain.Envelope(load_text(BARE, "bare.toml"))


def test_forms_owners_and_units_without_a_lexicon(bare):
    v = Voice(bare, lexicon_of(bare))
    assert [v.verb(b) for b in bare.spec.behaviours] == ["switch to palletizing", "teach", "switch to safe stop"]
    assert [v.past(b) for b in bare.spec.behaviours] == ["switched to palletizing", "taught", "switched to safe stop"]
    assert v.noun("operator.dist") == "the dist" and v.noun("station.fill") == "the fill"   # no group is "you"
    assert v.amount("station.fill", 90.0) == "90" and v.amount("operator.dist", 0.25) == "0.25 m"
    assert v.fact("operator.badge", True) == "the operator is wearing a badge"
    assert v.fact("operator.badge", False) == "the operator is not wearing a badge"
    assert v.says("gate_closed", {"station.gate": "open"}) == "gate equal to closed"


def test_answers_for_an_envelope_without_a_lexicon(bare):
    state = {"operator.dist": 0.2, "operator.badge": False, "station.fill": 90.0, "station.gate": "open"}
    s = Session(bare, StateTimeline(bare, state))
    a = s.ask("why did you stop?")
    assert a.text == ("I switched to safe stop because the operator must stay 0.5 m from the gate (now 0.2 m), "
                      "I need you to wear your badge, fill level at most 80 is required (it is 90.0) and gate "
                      "equal to closed is required.")
    a = s.ask("why didn't you palletize?")
    assert a.intent == "why_not" and a.content["behaviour_asked"] == "palletizing"
    assert "fill level at most 80 is required (it is 90.0)" in a.text
    assert "gate equal to closed is required" in s.ask("why not palletizing?").text
    a = s.ask("what if the badge were true?")           # after "why not palletizing?": for palletizing
    assert a.content["changes"] == {"operator.badge": {"from": False, "to": True}}
    assert a.content["target"] == "palletizing" and a.content["target_permitted"] is False
    assert a.text.startswith("No: even if the operator is wearing a badge, I could not switch to palletizing, "
                             "because the operator must stay 0.5 m from the gate")
    s.ask("what are you doing?")
    a = s.ask("what if the badge were true?")           # a fresh what-if: what the controller would do
    assert a.text.startswith("If the operator is wearing a badge, I would stay in safe stop mode, because the "
                             "operator must stay 0.5 m from the gate")
    a = s.ask("what are you doing?")
    assert a.text.startswith("Now I am in safe stop mode because") and "chose" not in a.text
    a = s.ask("banana")
    assert "\"Why did you switch to safe stop?\"" in a.text and "\"Why didn't you switch to palletizing?\"" in a.text
    for t in [x[1] for x in s.memory.history if not x[1].startswith("I answer")]:
        assert not problems(t), t


def test_status_questions_from_lexicon_variables(construction):
    s = session(construction, {**CONSTRUCTION_BASE, "human.x": 3.0})
    for q, var in [("how far am I?", "separation"), ("what is my distance?", "separation"),
                   ("how close are you?", "separation"), ("how fast are you going?", "robot.speed"),
                   ("what is your speed?", "robot.speed")]:
        a = s.ask(q)
        assert a.intent == "status" and a.content["asked"] == [var], (q, a.content)
    assert s.ask("how far am I?").text == "Now, the distance is 3 m."
    assert s.ask("how fast are you going?").text == "Now, my speed is 0.8 m/s."


def test_status_question_with_how_far_in_the_lexicon(construction):
    """The lexicon lists "how far" as words for the distance: still a status question."""
    lex = lexicon_of(construction)
    assert any(p.stems == ("how", "far") for p in lex.phrases)
    q = understand("how far am I?", lex)
    assert q.intent == "status" and q.variables == ["separation"]


def test_do_it_names_the_readings_that_differ(construction):
    s = session(construction, {**CONSTRUCTION_BASE, "human.x": 4.0, "human.side": "front", "robot.speed": 0.0})
    a = s.ask("what if I guide you?")
    assert a.content["feasible"] and s.memory.proposal.behaviour == "manual_follow"
    a = s.ask("do it")
    assert a.intent == "command" and not a.content["accepted"]
    assert set(a.content["differs"]) >= {"human.guiding", "human.side"}
    assert a.content["differs"]["human.guiding"] == {"what_if": True, "now": False}
    assert "in the what-if" in a.text and a.text.split("but now")[1].count("you are not guiding me") == 1
    assert a.to_json()["differs"]["human.guiding"]["now"] is False
