"""The paper's construction dialogue (Fig. construction_dialogue) on the simulated trace:
each turn's intent, grounding and resulting behaviour."""
from __future__ import annotations

from pathlib import Path

import pytest

from certexplain.dialogue import Session, TraceTimeline, load_scenario, simulate

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "forklift_occlusion.toml"


@pytest.fixture(scope="module")
def run(construction, tmp_path_factory):
    trace = tmp_path_factory.mktemp("golden") / "forklift.jsonl"
    result = simulate(construction, load_scenario(SCENARIO), trace)
    return result, trace


def test_trace_follows_the_story(run):
    result, _ = run
    order = [c["behaviour"] for c in result.changes]
    assert order[:3] == ["continue", "slow", "pause"]
    assert order[-1] == "manual_follow"
    assert result.ticks == 401 and sum(result.decisions.values()) == 401


def test_live_conversation(run, construction):
    result, _ = run
    said = {t.said: t for t in result.turns}
    slow = said["Why did you slow down?"]
    assert slow.answer.intent == "why" and slow.behaviour == "slow"
    assert slow.answer.constraints == ["visibility"]
    assert slow.answer.facts["env.visibility"] == pytest.approx(0.52)
    assert slow.answer.facts["P.v_min"] == 0.6

    stop = said["Why did you stop?"]
    assert stop.answer.intent == "why" and stop.behaviour == "pause"
    assert "visibility_slow" in stop.answer.constraints
    assert stop.answer.facts["env.visibility"] < stop.answer.facts["P.v_slow"]
    assert stop.answer.facts["env.occluder_zone"] == "zone_c"
    assert "Zone C" in stop.answer.text and "threshold" in stop.answer.text

    fork = said["Was it the forklift near the column?"]
    assert fork.answer.intent == "clarify" and fork.answer.content["verdict"] == "yes"
    assert fork.answer.facts["env.occluder"] == "forklift"
    assert fork.answer.facts["env.occluder_near"] == "column"
    assert fork.answer.text.startswith("Yes")

    guide = said["What if I guide you past it manually?"]
    a = guide.answer
    assert a.intent == "what_if" and a.content["target"] == "manual_follow"
    assert a.content["feasible"] is True
    assert a.facts["human.guiding"] is True and a.facts["P.guide_radius"] == 1.0
    assert "guidance_zone" in a.content["conditions"]
    assert "1.0 m on my right side" in a.text
    assert guide.behaviour == "pause"                     # a what-if changes nothing

    go = said["Do it. Let's go."]
    assert go.answer.intent == "command" and go.answer.request == "manual_follow"
    assert go.behaviour == "manual_follow" and go.answer.content["accepted"]
    assert go.answer.decision.request == "manual_follow"   # the controller judged the request
    assert "guidance_zone" in go.answer.content["conditions"]


def test_recorded_trace_replays_the_conversation(run, construction):
    _, trace = run
    s = Session(construction, TraceTimeline(trace, construction))
    s.at(12)
    a = s.ask("Why did you slow down?")
    assert (a.intent, a.behaviour, a.constraints) == ("why", "slow", ["visibility"])
    s.at(17)
    a = s.ask("Why did you stop?")
    assert a.behaviour == "pause" and a.constraints[0] == "visibility_slow"
    a = s.ask("Was it the forklift near the column?")
    assert a.content["verdict"] == "yes"
    a = s.ask("What if I guide you past it manually?")
    assert a.content["feasible"] and s.memory.proposal.behaviour == "manual_follow"
    # at t=17 the worker is far away: the controller refuses, with the why-not
    a = s.ask("Do it.")
    assert a.intent == "command" and not a.content["accepted"]
    assert a.decision.behaviour == "pause"
    assert "guidance_zone" in a.constraints
    # at t=24.5 (protective stop: the worker is close) they guide from the right within 1 m: granted
    s.at(24.5)
    s.ask("What if I guide you past it manually?")
    a = s.ask("Let's go")
    assert a.content["accepted"] and a.decision.behaviour == "manual_follow"


def test_why_stop_while_moving_finds_the_stop(run, construction):
    _, trace = run
    s = Session(construction, TraceTimeline(trace, construction), t=40)
    a = s.ask("Why did you slow down?")
    assert a.behaviour == "slow" and a.t < 14.5
