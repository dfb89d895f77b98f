"""The lexicon's new sections (groups, says styles, variable tables, fixed anchors, map) are
validated with errors naming the entry; `plot --map` draws any spec that declares positions,
turns its zones with the robot's heading, and refuses a spec without positions."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import certexplain
from certexplain.dialogue import Lexicon, Session, StateTimeline, load_scenario, simulate
from certexplain.dialogue.maplayout import default_map
from certexplain.errors import SpecError
from certexplain.loader import load_text

ROOT = Path(__file__).resolve().parent.parent
PALLET = ROOT / "specs" / "palletizing.toml"
CONSTRUCTION = ROOT / "tests" / "envelopes" / "construction.toml"   # the fixture's (exact) envelope


@pytest.mark.parametrize("raw,needle", [
    ({"groups": {"crowd": "you"}}, "'crowd' is not a state group"),
    ({"groups": {"human": "him"}}, "owner is one of you, me, the"),
    ({"says": {"visibility": "question"}}, "style is one of instruction, statement, condition"),
    ({"says": {"nope": "statement"}}, "'nope' is not a constraint"),
    ({"variables": {"human.x": {"words": ["x"], "colour": "red"}}}, "unknown key 'colour'"),
    ({"variables": {"human.x": {"owner": "them"}}}, "owner must be one of"),
    ({"variables": {"human.x": {"true": "yes"}}}, "true/false phrases belong to a bool"),
    ({"variables": {"human.side": {"says": "you are {where}"}}}, "{where} names no variable"),
    ({"behaviours": {"pause": {"verb": ""}}}, "must be a non-empty string"),
    ({"actions": {"a": {"words": ["go"], "move": "human", "away_from": [1]}}}, "fixed [x, y]"),
    ({"map": {"points": {}}}, "needs robot"),
    ({"map": {"robot": {"x": "robot.nope", "y": "robot.y"}}}, "'robot.nope' is not a variable"),
    ({"map": {"robot": {"x": "robot.x", "y": "robot.y", "heading": "human.side"}}}, "human.side is enum"),
    ({"map": {"robot": {"x": 0, "y": 0}, "zones": [{"radius": 1, "from": 0}]}}, "needs both from and to"),
    ({"map": {"robot": {"x": 0, "y": 0}, "zones": [{"radius": 1, "around": "dog"}]}}, "'dog' is not a point"),
    ({"map": {"robot": {"x": 0, "y": 0}, "caption": ["env.fog"]}}, "caption: 'env.fog'"),
    ({"map": {"robot": {"x": 0, "y": 0}, "points": {"w": {"collection": "workers", "x": "x", "y": "y"}}}},
     "'workers' is not a collection"),
    ({"map": {"robot": {"x": 0, "y": 0, "size": 3}}}, "unknown key 'size'"),
])
def test_bad_lexicon_entries_are_named(construction, raw, needle):
    with pytest.raises(SpecError) as e:
        Lexicon(construction, raw)
    assert needle in str(e.value) and "[lexicon" in str(e.value), str(e.value)


def test_owners_come_from_the_lexicon(construction):
    lex = Lexicon(construction, {"groups": {"env": "the", "human": "me"},
                                 "variables": {"robot.speed": {"owner": "the"}}})
    assert [lex.owner(v) for v in ("env.visibility", "human.x", "robot.x", "robot.speed", "separation")] == \
        ["the", "me", "me", "the", "me"]
    default = Lexicon(construction, {})
    assert [default.owner(v) for v in ("env.visibility", "human.x", "robot.x", "separation")] == \
        ["the", "you", "me", "the"]
    assert default.owner("workers[w1].x") == "the"            # a collection member's field


def test_a_move_action_makes_its_group_the_listener():
    env = certexplain.Envelope(load_text(MOVER, "m.toml"))
    s = Session(env, StateTimeline(env, {"crew.x": 1.0, "crew.y": 0.0}))
    a = s.ask("what if I back off 2 m?")
    assert a.content["changes"]["crew.x"]["to"] == pytest.approx(3.0)
    assert "If you were 3 m away" in a.text                     # crew moves: "you"; fixed anchor (0, 0)


MOVER = """
[envelope]
id = "mover"
version = "0"
[parameters]
d = { value = 2.0, unit = "m" }
[state.crew]
x = { type = "real", unit = "m", range = [-10, 10], actionable = true }
y = { type = "real", unit = "m", range = [-10, 10], actionable = true }
[define]
r = "sqrt(crew.x**2 + crew.y**2)"
[constraints.far]
holds = "r >= P.d"
says = "keep {P.d} m from the press (you are {r:.1f} m away)"
[behaviours]
press = { requires = ["far"], fallback = "hold" }
hold = { requires = [], terminal = true }
[policy]
nominal = "press"
[lexicon.actions]
back_off = { words = ["back off"], move = "crew", away_from = [0, 0] }
"""


def _plot(*args):
    return subprocess.run([sys.executable, "-m", "certexplain.cli", "plot", *args, "--json"],
                          capture_output=True, text=True, timeout=120)


def test_construction_map_from_its_lexicon(construction, tmp_path):
    trace = tmp_path / "f.jsonl"
    simulate(construction, load_scenario(ROOT / "scenarios" / "forklift_occlusion.toml"), trace)
    r = _plot(str(trace), "--out", str(tmp_path / "m.png"), "--spec", str(CONSTRUCTION), "--at", "24.5", "--map")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    zone = next(z for z in info["zones"] if z["label"].startswith("guidance zone"))
    assert (zone["from"], zone["to"], zone["radius"]) == (-180, 0, 1.0)          # heading 0: the right half
    assert info["points"]["worker"]["distance"] == pytest.approx(0.854, abs=1e-3)


def test_the_zones_turn_with_the_heading(tmp_path):
    env = certexplain.load(PALLET)
    trace = tmp_path / "p.jsonl"
    simulate(env, load_scenario(ROOT / "scenarios" / "palletizing_shift.toml"), trace)
    for at, heading in (("4", 60.0), ("10", -60.0)):
        r = _plot(str(trace), "--out", str(tmp_path / f"m{at}.png"), "--spec", str(PALLET), "--at", at, "--map")
        assert r.returncode == 0, r.stderr
        info = json.loads(r.stdout)
        sector = next(z for z in info["zones"] if z["label"] == "arm working sector")
        assert info["heading"] == pytest.approx(heading)
        assert (sector["from"], sector["to"]) == (pytest.approx(heading - 30), pytest.approx(heading + 30))


def test_default_map_and_no_positions(tmp_path):
    env = certexplain.Envelope(load_text(MOVER.split("[lexicon")[0] + SECOND, "m.toml"))
    layout = default_map(env.spec)
    assert layout.robot.x == "base.x" and [p.name for p in layout.points] == ["crew"]   # the non-actionable one
    spec = tmp_path / "none.toml"
    spec.write_text(NO_POSITIONS)
    sc = tmp_path / "s.toml"
    sc.write_text('[scenario]\nid = "s"\nduration = 1\n[[keyframes]]\nt = 0\n"cell.level" = 1.0\n')
    trace = tmp_path / "t.jsonl"
    simulate(certexplain.load(spec), load_scenario(sc), trace)
    r = _plot(str(trace), "--out", str(tmp_path / "x.png"), "--spec", str(spec), "--map")
    assert r.returncode == 2 and "Traceback" not in r.stderr + r.stdout
    err = json.loads(r.stdout)["error"]                 # under --json the error is JSON on stdout
    assert err["kind"] and "[lexicon.map]" in err["message"]


SECOND = """
[state.base]
x = { type = "real", unit = "m", range = [-10, 10] }
y = { type = "real", unit = "m", range = [-10, 10] }
"""
NO_POSITIONS = """
[envelope]
id = "tank"
version = "0"
[parameters]
most = { value = 5.0 }
[state.cell]
level = { type = "real", range = [0, 10] }
[constraints.low]
holds = "cell.level <= P.most"
[behaviours]
fill = { requires = ["low"], fallback = "idle" }
idle = { requires = [], terminal = true }
[policy]
nominal = "fill"
"""
