"""Scenario format: interpolation, relative keyframes, closed-loop motion, request events,
and the errors a malformed scenario or lexicon gives."""
from __future__ import annotations

import json
import textwrap

import pytest

import certexplain
from certexplain.dialogue import Lexicon, ScenarioError, load_scenario, simulate
from certexplain.errors import SpecError
from certexplain.trace import open_trace

BASE = """
[scenario]
id = "t"
rate = 2
duration = 4
[[keyframes]]
t = 0
"human.x" = 5.0
"human.y" = 0.0
"human.side" = "front"
"human.guiding" = false
"robot.x" = 0.0
"robot.y" = 0.0
"robot.speed" = 0.0
"robot.load" = 100.0
"env.visibility" = 0.9
"env.occluder" = "none"
"env.occluder_zone" = "none"
"env.occluder_near" = "none"
[[keyframes]]
t = 4
"env.visibility" = 0.1
"human.side" = "right"
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_interpolation_linear_and_step(construction, tmp_path):
    sc = load_scenario(write(tmp_path, BASE))
    assert sc.ticks == 9 and list(sc.times())[:3] == [0.0, 0.5, 1.0]
    s = sc.state_at(1.0, construction, {})
    assert s["env.visibility"] == pytest.approx(0.7)        # linear
    assert s["human.side"] == "front"                        # enum holds until its next keyframe
    assert sc.state_at(4.0, construction, {})["human.side"] == "right"
    r = simulate(construction, sc, tmp_path / "t.jsonl")
    recs = list(open_trace(tmp_path / "t.jsonl", construction))
    assert [x["t"] for x in recs] == [i / 2 for i in range(9)]
    assert recs[0]["behaviour"] == "continue" and recs[-1]["behaviour"] == "pause"
    assert sum(r.decisions.values()) == 9


def test_relative_keyframes_motion_and_requests(construction, tmp_path):
    text = BASE.replace('"robot.x" = 0.0\n"robot.y" = 0.0\n"robot.speed" = 0.0\n', "") \
               .replace('"human.x" = 5.0', '"human.x" = { from = "robot.x", offset = 5.0 }')
    text += """
[motion]
speed = "robot.speed"
x = "robot.x"
y = "robot.y"
heading = 90
start = [1.0, 2.0]
speeds = { continue = 1.0, slow = 0.5 }
[[events]]
t = 3
request = "pause"
"""
    sc = load_scenario(write(tmp_path, text))
    simulate(construction, sc, tmp_path / "m.jsonl")
    recs = list(open_trace(tmp_path / "m.jsonl", construction))
    assert recs[0]["state"]["robot.y"] == 2.0 and recs[0]["state"]["robot.speed"] == 0.0
    assert recs[2]["state"]["robot.y"] == pytest.approx(3.0)      # 1 m/s north for 1 s
    assert recs[2]["state"]["robot.x"] == pytest.approx(1.0)
    assert recs[2]["state"]["human.x"] == pytest.approx(6.0)      # relative to the robot
    assert recs[6]["request"] == "pause" and recs[6]["behaviour"] == "pause"
    assert recs[7]["state"]["robot.speed"] == 0.0


@pytest.mark.parametrize("edit,needle", [
    (lambda t: t.replace('"robot.load" = 100.0\n', ""), "missing robot.load"),
    (lambda t: t.replace('"env.visibility" = 0.1', '"env.visibility" = 1.5'), "outside the range"),
    (lambda t: t.replace('"env.visibility" = 0.1', '"env.nope" = 0.1'), "not a variable"),
    (lambda t: t + '[[events]]\nt = 1\nrequest = "dance"\n', "dance"),
    (lambda t: t + '[[events]]\nt = 1\n', "exactly one of"),
    (lambda t: t.replace("t = 4\n", "t = -1\n", 1), "time order"),
    (lambda t: t.replace('id = "t"', 'id = "t"\nenvelope = "cobot-cell"'), "written for envelope"),
    (lambda t: t + "[extra]\n", "unknown section"),
])
def test_bad_scenarios(construction, tmp_path, edit, needle):
    with pytest.raises(ScenarioError if needle != "dance" else certexplain.errors.CertexplainError) as e:
        simulate(construction, load_scenario(write(tmp_path, edit(BASE))), tmp_path / "x.jsonl")
    assert needle in str(e.value)


def test_not_toml(tmp_path):
    with pytest.raises(ScenarioError, match="not TOML"):
        load_scenario(write(tmp_path, "[scenario\n"))
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.toml")


@pytest.mark.parametrize("raw,needle", [
    ({"behaviours": {"dance": ["boogie"]}}, "'dance' is not a behaviour"),
    ({"entities": {"f": {"words": ["f"], "facts": {"env.occluder": "tractor"}}}}, "not one of"),
    ({"entities": {"f": {"words": ["f"]}}}, "needs facts"),
    ({"actions": {"a": {"words": ["x"], "move": "human"}}}, "away_from or toward"),
    ({"actions": {"a": {"words": ["x"], "move": "env", "toward": "robot"}}}, "has no position"),
    ({"actions": {"a": {"words": ["x"], "set": {"human.guiding": True}, "target": "nap"}}}, "'nap'"),
    ({"variables": {"env.fog": ["fog"]}}, "not a variable or definition"),
    ({"causes": {"visibility": "blocked by {env.smoke}"}}, "names no variable"),
    ({"colours": {}}, "unknown key 'colours'"),
])
def test_bad_lexicon(construction, raw, needle):
    with pytest.raises(SpecError) as e:
        Lexicon(construction, raw)
    assert needle in str(e.value) and "[lexicon" in str(e.value)


def test_bad_lexicon_in_cli(tmp_path):
    """A lexicon problem is bad input for `ask` (exit 2, no traceback)."""
    import subprocess, sys
    from conftest import CONSTRUCTION
    spec = tmp_path / "c.toml"
    spec.write_text(CONSTRUCTION.read_text().replace('"robot.speed"    = ["speed"', '"robot.speedy"    = ["speed"'))
    st = tmp_path / "s.json"
    st.write_text(json.dumps({"human.x": 1}))
    r = subprocess.run([sys.executable, "-m", "certexplain.cli", "ask", str(spec), "--state", str(st), "why?"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "[lexicon.variables]" in r.stderr and "Traceback" not in r.stderr
