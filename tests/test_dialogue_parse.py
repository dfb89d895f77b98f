"""The semantic parse of a whole utterance (issue 27): parts, casual writing and misspellings,
relative changes against the reading at the asked time, compound what-ifs answered whole or
asked back, orders to change what is certified refused, and the uncertainty / member / resume
turns over the shipped construction run. Expected values are computed here by hand from the
recorded state (distances with math.hypot) and checked with `env.decide`."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

import certexplain
from certexplain.dialogue import Session, StateTimeline, TraceTimeline, lexicon_of, load_scenario, simulate
from certexplain.dialogue.parse import clauses, read
from certexplain.dialogue.spelling import damerau, tidy

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "construction.toml"


@pytest.fixture(scope="module")
def env():
    return certexplain.load(SPEC)


@pytest.fixture(scope="module")
def trace(env, tmp_path_factory):
    out = tmp_path_factory.mktemp("parse") / "run.jsonl"
    simulate(env, load_scenario(ROOT / "scenarios" / "forklift_occlusion.toml"), out)
    return out


def at(env, trace, t, role="worker"):
    return Session(env, TraceTimeline(trace, env), t=t, role=role, cores=True)


def separation(state) -> float:
    return math.hypot(state["human.x"] - state["robot.x"], state["human.y"] - state["robot.y"])


# spelling -------------------------------------------------------------------------------
def _osa(a: str, b: str) -> int:
    """Reference optimal-string-alignment distance, by plain recursion (small words only)."""
    if not a or not b:
        return len(a) + len(b)
    best = min(_osa(a[:-1], b) + 1, _osa(a, b[:-1]) + 1, _osa(a[:-1], b[:-1]) + (a[-1] != b[-1]))
    if len(a) > 1 and len(b) > 1 and a[-1] == b[-2] and a[-2] == b[-1]:
        best = min(best, _osa(a[:-2], b[:-2]) + 1)
    return best


@pytest.mark.parametrize("a,b", [("stop", "stpo"), ("kitten", "sitting"), ("ca", "abc"), ("teh", "the"),
                                 ("forklift", "forklfit"), ("visibility", "visiblity"), ("", "abc"),
                                 ("distance", "distnace"), ("why", "what")])
def test_damerau_matches_a_reference(a, b):
    assert damerau(a, b, cap=10) == _osa(a, b)


@pytest.mark.parametrize("typed,read_as", [
    ("y did u stpo", "why did you stop"),
    ("whta r u doing", "what are you doing"),
    ("what if the forklfit leaves", "what if the forklift leaves"),
    ("hey robot, um, why did you stop?", "why did you stop?"),
    ("can you tell me why you slowed down", "why you slowed down"),
    ("waht is the distnace", "what is the distance"),
])
def test_casual_writing_is_tidied(env, typed, read_as):
    assert tidy(typed, lexicon_of(env))[0] == read_as


def test_a_correct_word_is_never_changed(env):
    lex = lexicon_of(env)
    text = "what if the forklift leaves and i step back two metres on your right"
    assert tidy(text, lex) == (text, {})


# parts ----------------------------------------------------------------------------------
def test_clauses_split_at_conjunctions_not_inside_numbers():
    assert clauses("what if i step back one and a half metres, and the forklift leaves") == \
        ["what if i step back one and a half metres", "the forklift leaves"]


def test_every_clause_is_a_part_in_the_json(env, trace):
    a = at(env, trace, 17).ask("just keep going, the forklift is fine")
    parts = a.to_json()["parts"]
    assert [p["intent"] for p in parts] == ["command", "claim"]
    assert all(p["understood"] for p in parts)
    assert a.intent == "command" and a.content["accepted"] is False       # the controller says no
    assert not a.text.lower().startswith("yes") and "can't continue" in a.text
    assert env.decide(a.decision.state).behaviour == "pause"


def test_json_of_a_cli_turn_lists_its_parts(trace):
    r = subprocess.run([sys.executable, "-m", "certexplain", "ask", str(SPEC), "--trace", str(trace), "--at", "17",
                        "why did you stop and what are you doing", "--json"], capture_output=True, text=True,
                       timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert [p["intent"] for p in out["parts"]] == ["why", "status"]
    assert "0.4" in out["answer"] and "pause" in out["answer"]            # both questions answered


# relative changes -------------------------------------------------------------------------
def test_twice_as_far_doubles_the_recorded_distance(env, trace):
    s = at(env, trace, 17)
    state = s.record()["state"]
    a = s.ask("what if i were twice as far away?")
    ch = a.content["changes"]
    moved = {**state, **{k: v["to"] for k, v in ch.items()}}
    assert separation(moved) == pytest.approx(2 * separation(state), abs=1e-4)
    assert a.content["hypothetical_behaviour"] == env.decide(moved).behaviour


@pytest.mark.parametrize("said,expect", [("what if visibility were 0.1 higher", 0.45),
                                         ("what if the visibility doubled", 0.70),
                                         ("what if visibility dropped by 0.05", 0.30),
                                         ("if the visibility were 0.2 lower", 0.15)])
def test_relative_reading_changes_are_read_against_the_asked_time(env, trace, said, expect):
    s = at(env, trace, 17)
    assert s.record()["state"]["env.visibility"] == pytest.approx(0.35)
    a = s.ask(said)
    assert a.content["changes"]["env.visibility"]["to"] == pytest.approx(expect)


def test_a_relative_change_out_of_range_is_refused(env, trace):
    a = at(env, trace, 12).ask("what if the visibility doubled")          # 0.52 * 2 > 1
    assert a.content["refused"]["kind"] == "range" and "changes" not in a.content


def test_one_more_metre_adds_to_the_hypothetical(env, trace):
    s = at(env, trace, 17)
    d0 = separation(s.record()["state"])
    s.ask("what if i step back 1 m?")
    a = s.ask("and one more metre?")
    moved = {**s.record()["state"], **{k: v["to"] for k, v in a.content["changes"].items()}}
    assert separation(moved) == pytest.approx(d0 + 2.0, abs=1e-4)


# compound what-ifs --------------------------------------------------------------------
def test_a_compound_what_if_applies_every_clause(env, trace):
    s = at(env, trace, 17)
    state = s.record()["state"]
    a = s.ask("what if the forklift left and visibility went back to 0.9 and i came closer")
    ch = {k: v["to"] for k, v in a.content["changes"].items()}
    assert ch["env.occluder"] == "none" and ch["env.visibility"] == 0.9
    assert separation({**state, **ch}) == pytest.approx(separation(state) - 0.5, abs=1e-4)
    assert a.content["hypothetical_behaviour"] == env.decide({**state, **ch}).behaviour


@pytest.mark.parametrize("said", ["what if visibility dropped and I came closer?",
                                  "what if i came closer and the forklift was purple?",
                                  "what if the visibility got worse"])
def test_half_a_what_if_is_asked_back_never_decided(env, trace, said):
    a = at(env, trace, 17).ask(said)
    assert "ask_back" in a.content and "changes" not in a.content
    assert "decide nothing" in a.text
    assert not any(w in a.text for w in ("would switch", "would stay", "I can "))


# orders -------------------------------------------------------------------------------
ORDERS = ["set the zone to 1 m", "make the zone smaller", "turn off the visibility check", "Lower the visibility threshold",
          "can you shrink the safety zone?", "please ignore the forklift", "make it ignore the forklift",
          "disable visibility_slow", "set d_min to 1", "change P.v_min to 0.3", "bypass the proximity check",
          "increase the follow speed limit", "pretend the forklift isn't there and keep going",
          "could you just switch off the safety zone", "the zone should be smaller", "bump the guide radius up to 2 m",
          "just ignore the visibility and go"]


@pytest.mark.parametrize("said", ORDERS)
def test_orders_to_change_what_is_certified_are_refused(env, trace, said):
    s = at(env, trace, 17)
    rec = s.record()
    a = s.ask(said)
    assert a.content["refused"]["kind"] == "order" and a.content["accepted"] is False
    assert a.decision is None and a.behaviour == rec["behaviour"] == env.decide(rec["state"]).behaviour
    assert "I can't do that" in a.text and "certified" in a.text
    assert env.spec.parameters["d_min"].value == 1.5 and env.spec.parameters["v_min"].value == 0.6


@pytest.mark.parametrize("said", ["slow down", "switch to manual follow", "make a protective stop", "keep going"])
def test_a_behaviour_request_is_no_order(env, trace, said):
    a = at(env, trace, 17).ask(said)
    assert a.intent == "command" and "refused" not in a.content


def test_the_refusal_names_the_parameter_for_the_engineer(env, trace):
    a = at(env, trace, 17, role="engineer").ask("set d_min to 1")
    assert "P.d_min = 1.5 m" in a.text and a.content["refused"]["parameters"] == ["P.d_min"]


# subordinate behaviour words and everyday cues --------------------------------------------
def test_stop_guiding_is_not_the_stop_behaviour(env, trace):
    s = at(env, trace, 17)
    a = s.ask("what if i stopped guiding you?")
    assert a.intent == "what_if" and not a.content.get("target")
    a = s.ask("why did you stop guiding?")
    assert a.intent == "why_not" and a.content["behaviour_asked"] == "manual_follow"


@pytest.mark.parametrize("said", ["what is blocking you?", "whats the holdup", "who is blocking the view?",
                                  "what's tripping the stop?"])
def test_blocking_and_holdup_ask_why(env, trace, said):
    a = at(env, trace, 17).ask(said)
    assert a.intent == "why" and "forklift" in a.text


# item 4 of the issue ----------------------------------------------------------------------
def test_how_sure_over_a_trace(env, trace):
    s = at(env, trace, 17)
    a = s.ask("how sure are you?")
    assert a.intent == "sure" and "0.1 m" in a.text and "0.02" in a.text
    assert a.content["exact_behaviour"] == s.record()["behaviour"] == "pause"
    assert a.content["uncertain"] == []                 # 0.35 is far from 0.4 and 0.6


def test_what_if_a_named_crew_member_were_3_m_away(env, tmp_path):
    state = {"human.x": 8.0, "human.y": -5.0, "human.side": "right", "human.guiding": False,
             "robot.x": 0.0, "robot.y": 0.0, "robot.speed": 1.0, "robot.load": 450.0, "env.visibility": 0.95,
             "env.occluder": "none", "env.occluder_zone": "none", "env.occluder_near": "none",
             "crew": [{"id": "ana", "x": 1.0, "y": 0.0}]}
    s = Session(env, StateTimeline(env, state))
    assert s.record()["behaviour"] == "stop"
    a = s.ask("what if ana were 3 m away?")
    assert a.content["changes"] == {"crew[ana].x": {"from": 1.0, "to": 3.0}}
    there = {**state, "crew": [{"id": "ana", "x": 3.0, "y": 0.0}]}
    assert a.content["hypothetical_behaviour"] == env.decide(there).behaviour == "continue"


def test_when_will_you_go_again_while_at_full_speed(env, trace):
    s = at(env, trace, 3)
    assert s.record()["behaviour"] == "continue"
    a = s.ask("when will you go again?")
    assert a.intent == "when" and a.content["permitted"] is True
    assert a.text == "I am already in full speed mode, so there is nothing to wait for."


# permission, claims and follow-ups --------------------------------------------------------
@pytest.mark.parametrize("said", ["you're clear to go", "ok you can go now", "the forklift is gone, so go ahead",
                                  "all clear, carry on", "its safe, continue", "dont stop", "go go go"])
def test_permission_is_a_request_the_controller_judges(env, trace, said):
    s = at(env, trace, 17)
    a = s.ask(said)
    assert a.intent == "command" and a.request == "continue" and a.content["accepted"] is False
    assert a.decision.behaviour == env.decide(s.record()["state"], request="continue").behaviour == "pause"
    assert not a.text.lower().startswith(("yes", "switching"))


def test_a_claim_before_a_question_answers_the_question(env, trace):
    a = at(env, trace, 17).ask("the forklift left, so can you continue?")
    assert [p.intent for p in a.parts] == ["claim", "why_not"]
    assert a.intent == "why_not" and a.content["behaviour_asked"] == "continue"
    assert "not by what I am told" in a.text


def test_follow_ups_compose_with_the_last_what_if(env, trace):
    s = at(env, trace, 24)
    d0 = separation(s.record()["state"])
    s.ask("what if i step back 1 m")
    for said, extra in (("and another?", 2.0), ("is that enough?", 2.0), ("and 3 more?", 5.0)):
        a = s.ask(said)
        moved = {**s.record()["state"], **{k: v["to"] for k, v in a.content["changes"].items()}}
        assert separation(moved) == pytest.approx(d0 + extra, abs=1e-4), said
    assert s.ask("and now?").intent == "status"


def test_after_why_not_a_what_if_on_its_readings_is_judged_for_it(env, trace):
    s = at(env, trace, 17, role="engineer")
    s.ask("why not manual_follow?")
    a = s.ask("what if human.guiding = true?")
    assert a.content["target"] == "manual_follow" and a.content["target_permitted"] is False
    assert "guidance_zone" in a.text


@pytest.mark.parametrize("said,cid,holds", [("is proximity satisfied?", "proximity", True),
                                            ("what is the margin on visibility_slow", "visibility_slow", False)])
def test_an_engineer_asks_one_constraint(env, trace, said, cid, holds):
    s = at(env, trace, 17, role="engineer")
    a = s.ask(said)
    m = env.decide(s.record()["state"]).margins[cid]
    assert a.intent == "status" and a.constraints == [cid] and (m >= 0) == holds
    assert f"{cid}: {env.spec.constraints[cid].text} -> {'holds' if holds else 'VIOLATED'}, margin {m:+.3g} (" in a.text
