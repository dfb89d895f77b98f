"""Dialogue memory follow-ups, role differences, and the CLI (ask, chat through a pty,
simulate, demo, plot) with its bad-input refusals."""
from __future__ import annotations

import json
import os
import re
import select
import subprocess
import sys
from pathlib import Path

import pytest

from certexplain.dialogue import Session, StateTimeline, TraceTimeline, load_scenario, simulate

ROOT = Path(__file__).resolve().parent.parent
SPEC = str(ROOT / "tests" / "envelopes" / "construction.toml")   # the fixture's (exact) envelope
SCENARIO = ROOT / "scenarios" / "forklift_occlusion.toml"
CLOSE = {"human.x": 1.0, "human.y": 0.0, "human.side": "front", "human.guiding": False,
         "robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.0, "robot.load": 300.0,
         "env.visibility": 0.9, "env.occluder": "none", "env.occluder_zone": "none", "env.occluder_near": "none"}


@pytest.fixture(scope="module")
def trace(construction, tmp_path_factory):
    path = tmp_path_factory.mktemp("mem") / "forklift.jsonl"
    simulate(construction, load_scenario(SCENARIO), path)
    return path


def cli(*args, stdin=None):
    return subprocess.run([sys.executable, "-m", "certexplain.cli", *args], capture_output=True,
                          text=True, input=stdin, timeout=120)


def test_step_back_follow_ups_compose(construction):
    s = Session(construction, StateTimeline(construction, CLOSE))
    assert s.record()["behaviour"] == "stop"
    a = s.ask("What if I step back?")
    assert a.content["changes"]["human.x"]["to"] == pytest.approx(2.0)
    assert a.content["hypothetical_behaviour"] == "continue"
    a = s.ask("what about 0.3 m?")                       # replaces the amount
    assert a.content["changes"]["human.x"]["to"] == pytest.approx(1.3)
    assert a.content["hypothetical_behaviour"] == "stop"
    a = s.ask("and if I step back one more metre?")       # adds to the hypothetical
    assert a.content["changes"]["human.x"]["to"] == pytest.approx(2.3)
    assert a.content["hypothetical_behaviour"] == "continue"
    assert s.record()["state"]["human.x"] == 1.0          # the recorded state is untouched


def test_repeated_why_goes_deeper(construction, trace):
    s = Session(construction, TraceTimeline(trace, construction), t=17)
    a0 = s.ask("Why did you stop?")
    a1 = s.ask("why?")
    a2 = s.ask("why?")
    assert [a.content["level"] for a in (a0, a1, a2)] == [0, 1, 2]
    assert len({a0.text, a1.text, a2.text}) == 3
    assert set(a1.constraints) == {"visibility", "visibility_slow"}      # all of C_t, with margins
    assert "short by" in a1.text
    assert a2.content["sufficient_reason"]                             # the sufficient reason
    assert "env.visibility" in a2.content["sufficient_reason"]
    s.at(12)                                                            # a new decision: back to level 0
    assert s.ask("why did you slow down?").content["level"] == 0


def test_entity_and_time_in_memory(construction, trace):
    s = Session(construction, TraceTimeline(trace, construction), t=40)
    a = s.ask("why did you slow down at 12 s?")            # a time named in the question
    assert s.t == 12 and a.behaviour == "slow"
    s.ask("Was it the forklift?")
    a = s.ask("what if it leaves?")                          # "it": the entity under discussion
    assert a.content["changes"] == {"env.occluder": {"from": "forklift", "to": "none"}}
    assert a.content["hypothetical_behaviour"] == "slow"     # the reading itself is unchanged
    a = s.ask("what is going on at t = 30?")
    assert a.intent == "status" and a.behaviour == "manual_follow" and s.t == 30


def test_bad_readings_are_named_not_guessed(construction):
    bad = {**CLOSE, "human.x": 5.0, "env.visibility": None}
    for role in ("worker", "engineer"):
        s = Session(construction, StateTimeline(construction, bad), role=role)
        a = s.ask("why did you stop?")
        assert a.behaviour == "pause" and a.constraints[0] == "visibility_slow"
        assert ("unusable (missing)" in a.text) if role == "worker" else ("fail-safe" in a.text)
        a = s.ask("what if I guide you?")
        assert a.content["feasible"] is False and a.content["counterfactual"]["status"] == "unknown"
        if role == "worker":
            assert "can't tell" in a.text and "_" not in a.text


def test_unknown_and_ask_back(construction):
    s = Session(construction, StateTimeline(construction, CLOSE))
    a = s.ask("banana")
    assert a.intent == "unknown" and "Why did you" in a.text and "What if" in a.text
    a = s.ask("what about 2 m?")                 # nothing to refine yet
    assert a.intent == "what_if" and "of what" in a.text
    a = s.ask("Do it")                           # no feasible what-if yet: nothing is requested
    assert a.intent == "command" and a.request is None and a.decision is None


def test_short_variable_names_resolve(construction):
    s = Session(construction, StateTimeline(construction, CLOSE))
    a = s.ask("what if x = 3")                  # human.x is the actionable one
    assert a.content["changes"] == {"human.x": {"from": 1.0, "to": 3.0}}
    a = s.ask("what if your x = -2")            # "your": the robot's
    assert a.content["changes"] == {"robot.x": {"from": 0.0, "to": -2.0}}


def test_clarify_no_and_not_the_reason(construction, trace):
    s = Session(construction, TraceTimeline(trace, construction), t=17)
    s.ask("why did you stop?")
    a = s.ask("Was it the stacked materials?")
    assert a.content["verdict"] == "no" and "forklift" in a.text
    a = s.ask("was it the forklift near the stack?")
    assert a.content["verdict"] == "partly"


def test_roles(construction, trace):
    w = Session(construction, TraceTimeline(trace, construction), t=17, role="worker")
    e = Session(construction, TraceTimeline(trace, construction), t=17, role="engineer")
    for q in ("Why did you stop?", "Why didn't you continue?", "What if I guide you past it manually?"):
        tw, te = w.ask(q).text, e.ask(q).text
        assert not re.search(r"\b[a-z]+_[a-z_]+\b|P\.|sha256|margin", tw), tw
        assert construction.digest[:12] in te and "margin" in te
        assert len(tw) < len(te)
    assert "P.v_slow" in e.ask("why did you stop?").text


def test_ask_json(trace):
    r = cli("ask", SPEC, "--trace", str(trace), "--at", "17", "Why did you stop?", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["intent"] == "why" and out["answer"]
    assert "visibility_slow" in out["grounding"]["constraints"]
    assert out["grounding"]["facts"]["env.occluder"] == "forklift"


def test_ask_state_file(tmp_path):
    f = tmp_path / "s.json"
    f.write_text(json.dumps(CLOSE))
    r = cli("ask", SPEC, "--state", str(f), "why did you stop?", "--role", "engineer")
    assert r.returncode == 0 and "proximity" in r.stdout


@pytest.mark.parametrize("args,needle", [
    (["--at", "99"], "outside the trace"),
    (["--at", "-1"], "outside the trace"),
    (["--role", "boss"], "role 'boss'"),
])
def test_bad_input_exit_2(trace, args, needle):
    r = cli("ask", SPEC, "--trace", str(trace), "why?", *args)
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr


def test_trace_of_another_envelope_refused(trace, tmp_path):
    other = tmp_path / "other.toml"
    other.write_text(Path(SPEC).read_text().replace('v_min         = { value = 0.6', 'v_min         = { value = 0.7'))
    r = cli("ask", str(other), "--trace", str(trace), "why?")
    assert r.returncode == 2 and "digest" in r.stderr and "Traceback" not in r.stderr
    junk = tmp_path / "junk.jsonl"
    junk.write_text("hello\n")
    r = cli("ask", SPEC, "--trace", str(junk), "why?")
    assert r.returncode == 2 and "not a certexplain trace" in r.stderr


def test_torn_tail_is_ignored_and_reported(trace, tmp_path):
    torn = tmp_path / "torn.jsonl"
    data = trace.read_bytes()
    torn.write_bytes(data[: len(data) - 40])                 # the writer stopped mid-line
    r = cli("ask", SPEC, "--trace", str(torn), "what are you doing?", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["behaviour"] == "manual_follow" and out["t"] == pytest.approx(39.9)
    assert "torn last record ignored" in r.stderr


def test_bad_scenario_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scenario]\nid = "x"\n[[keyframes]]\nt = 0\n"env.visibility" = 0.5\n')
    r = cli("simulate", SPEC, str(bad), "--trace", str(tmp_path / "t.jsonl"))
    assert r.returncode == 2 and "missing" in r.stderr and "Traceback" not in r.stderr


def test_chat_through_a_pty(trace):
    """chat over a pseudo-terminal: prompts, :at, :role, memory across turns, :quit."""
    import pty
    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "certexplain.cli", "chat", SPEC, "--trace", str(trace)],
                         stdin=slave, stdout=slave, stderr=slave, close_fds=True)
    os.close(slave)
    buf = b""

    def until(token: bytes, timeout=60.0):
        nonlocal buf
        import time
        end = time.time() + timeout
        while token not in buf and time.time() < end:
            r, _, _ = select.select([master], [], [], 0.5)
            if r:
                try:
                    buf += os.read(master, 65536)
                except OSError:
                    break
        assert token in buf, buf.decode(errors="replace")[-2000:]

    def send(line: str):
        os.write(master, line.encode() + b"\n")

    try:
        until(b"you> ")
        send(":at 17"); until(b"pause]")
        send("Why did you stop?"); until(b"Zone C")
        send("Was it the forklift near the column?"); until(b"Yes")
        send("What if I guide you past it manually?"); until(b"manual-follow mode")
        send(":at 24.5"); until(b"stop]")
        send("what if I guide you?"); until(b"manual-follow")
        send("Do it."); until(b"Switching to manual-follow")
        send(":role engineer"); until(b"[role: engineer]")
        send("why?"); until(b"sha256:")
        send(":quit")
        p.wait(timeout=30)
        assert p.returncode == 0
    finally:
        if p.poll() is None:
            p.kill()
        os.close(master)


def test_chat_without_tty(trace):
    r = cli("chat", SPEC, "--trace", str(trace), stdin=":help\n:at 17\nwhy did you stop?\nwhy?\n:at 500\n:history\n:quit\n")
    assert r.returncode == 0 and ":role worker|engineer" in r.stdout and "you> why?" in r.stdout
    assert "Zone C" in r.stdout and "short by" in r.stdout and "outside the trace" in r.stdout


def test_demo_and_simulate_and_plot(tmp_path):
    r = cli("demo")
    assert r.returncode == 0, r.stderr
    for said in ("Why did you stop?", "Was it the forklift near the column?",
                 "What if I guide you past it manually?", "Do it. Let's go.", "Switching to manual-follow"):
        assert said in r.stdout
    t = tmp_path / "t.jsonl"
    r = cli("simulate", SPEC, str(SCENARIO), "--trace", str(t), "--json")
    out = json.loads(r.stdout)
    assert out["ticks"] == 401 and out["decisions"]["manual_follow"] > 0
    png = tmp_path / "timeline.png"
    r = cli("plot", str(t), "--out", str(png), "--at", "17", "--spec", SPEC, "--json")
    assert r.returncode == 0 and png.stat().st_size > 20_000
    assert [b["behaviour"] for b in json.loads(r.stdout)["bands"]][:3] == ["continue", "slow", "pause"]
    mp = tmp_path / "map.png"
    r = cli("plot", str(t), "--out", str(mp), "--at", "19", "--map", "--spec", SPEC,
            "--target", "manual_follow", "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["counterfactual"]["status"] in ("optimal", "feasible") and mp.stat().st_size > 20_000
    r = cli("plot", str(t), "--out", str(mp), "--map")
    assert r.returncode == 2 and "--spec" in r.stderr
