"""Time on the command line and in the dialogue (docs/time.md): a recorded run of the
construction envelope's settling time, explained from the trace alone."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

import certexplain
from certexplain.dialogue import load_scenario, simulate
from certexplain.trace import open_trace

from conftest import CONSTRUCTION, ROOT

SCENARIO = ROOT / "scenarios" / "forklift_clears.toml"


def cli(*args):
    p = subprocess.run([sys.executable, "-m", "certexplain", *map(str, args)],
                       capture_output=True, text=True, timeout=120)
    return p.returncode, p.stdout, p.stderr


@pytest.fixture(scope="module")
def run(tmp_path_factory, construction):
    path = tmp_path_factory.mktemp("time") / "clears.jsonl"
    simulate(construction, load_scenario(SCENARIO), path)
    return path


def test_the_trace_records_the_memory_of_each_tick(run, construction):
    recs = list(open_trace(run, construction))
    assert all("memory" in r and "within1.last" in r["memory"] for r in recs[1:])
    ctl = construction.controller()
    for r in recs:
        d = ctl.step({**r["state"]}, r["request"])
        assert d.behaviour == r["behaviour"]
    first_continue = next(r["t"] for r in recs if r["behaviour"] == "continue" and r["t"] > 1)
    # the view clears at t = 1.7 (interpolated 0.672 >= 0.6); 2 s of settling after 1.6
    assert first_continue == pytest.approx(3.7)


def test_why_at_a_tick_says_how_long_and_when(run):
    code, out, err = cli("why", CONSTRUCTION, "--trace", run, "--at", 3, "--json")
    assert code == 0, err
    a = json.loads(out)
    assert (a["behaviour"], a["candidate"], a["t"]) == ("slow", "continue", 3.0)
    assert a["resume_at"] == pytest.approx(3.6) and a["resume_at"] > 3.6 - 1e-12
    assert "1.4 s ago" in a["text"] and "the window is 2 s" in a["text"]


def test_the_cli_answer_is_the_controllers(run, construction):
    recs = list(open_trace(run, construction))
    ctl = construction.controller()
    for r in recs:
        ctl.step({**r["state"]}, r["request"])
        if r["t"] == pytest.approx(3.0):
            break
    code, out, _ = cli("why", CONSTRUCTION, "--trace", run, "--at", 3, "--json")
    assert json.loads(out)["resume_at"] == ctl.why().resume_at == ctl.resume_at()


def test_why_not_and_counterfactual_say_wait(run):
    code, out, _ = cli("why-not", CONSTRUCTION, "--trace", run, "--at", 3, "--behaviour", "continue", "--json")
    assert code == 0
    assert json.loads(out)["wait"] == pytest.approx(0.6)
    code, out, _ = cli("counterfactual", CONSTRUCTION, "--trace", run, "--at", 3, "--target", "continue")
    assert code == 0 and "wait 0.6 s" in out


def test_at_without_a_trace_and_a_time_before_the_run_are_errors(run, tmp_path):
    s = tmp_path / "s.json"
    s.write_text(json.dumps(dict(list(open_trace(run))[0]["state"])))
    code, _, err = cli("why", CONSTRUCTION, "--state", s, "--at", 3)
    assert code == 2 and "--at applies to --trace only" in err
    code, _, err = cli("why", CONSTRUCTION, "--trace", run, "--at", -5)
    assert code == 2 and "no tick recorded" in err and "Traceback" not in err


@pytest.mark.parametrize("question, words", [
    ("Why are you still slow?", ["2.0 s", "3.6 s"]),
    ("When will you go again?", ["3.6 s", "in 0.6 s"]),
])
def test_the_dialogue_answers_over_time(run, question, words):
    code, out, err = cli("ask", CONSTRUCTION, "--trace", run, "--at", 3, question)
    assert code == 0, err
    for w in words:
        assert w in out, out
