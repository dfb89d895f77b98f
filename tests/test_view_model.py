"""`certexplain view`'s data (no browser): the timeline's stretches against the trace file read
by hand, the drawing model that `plot --map` and the page share (members of every collection,
the occluder, zones, counterfactual and what-if positions), and the static page's content."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from html.parser import HTMLParser

import pytest

import certexplain
from certexplain.dialogue.maplayout import parse_map
from certexplain.dialogue.scenario import load_scenario
from certexplain.dialogue.simulate import simulate
from certexplain.trace import open_trace
from certexplain.view.model import View
from certexplain.view.scene import MEMBER, scene

from conftest import ROOT, SHIPPED_CONSTRUCTION, SPECS

CROWD = SPECS / "construction-crowd.toml"


@pytest.fixture(scope="module")
def forklift(tmp_path_factory):
    env = certexplain.load(SHIPPED_CONSTRUCTION)
    path = tmp_path_factory.mktemp("view") / "forklift.jsonl"
    simulate(env, load_scenario(ROOT / "scenarios" / "forklift_occlusion.toml"), path)
    return env, path


@pytest.fixture(scope="module")
def crowd(tmp_path_factory):
    env = certexplain.load(CROWD)
    path = tmp_path_factory.mktemp("view") / "crowd.jsonl"
    simulate(env, load_scenario(ROOT / "scenarios" / "crowded_site.toml"), path)
    return env, path


def _lines(path) -> list[dict]:
    """The trace's records, read from the file without certexplain."""
    with open(path) as f:
        return [json.loads(line) for line in f.read().splitlines()[1:] if line.strip()]


def _changes(path) -> list[dict]:
    out = []
    for r in _lines(path):
        if not out or r["behaviour"] != out[-1]["behaviour"]:
            out.append(r)
    return out


@pytest.mark.parametrize("which", ["forklift", "crowd"])
def test_one_stretch_per_decision_change(which, request):
    env, path = request.getfixturevalue(which)
    o = View(env, path).overview()
    by_hand = _changes(path)
    assert [(s["behaviour"], s["t_start"]) for s in o["stretches"]] == [(r["behaviour"], r["t"]) for r in by_hand]
    assert [s["binding"] for s in o["stretches"]] == [r["binding"] for r in by_hand]
    assert [s["t_end"] for s in o["stretches"]] == [r["t"] for r in by_hand[1:]] + [_lines(path)[-1]["t"]]
    assert o["ticks"] == len(_lines(path)) and o["constraints"] == list(by_hand[0]["margins"])


def test_a_forged_stretch_is_flagged_and_explained_as_its_state_decides(forklift, tmp_path):
    env, path = forklift
    lines = path.read_text().splitlines()
    i = next(k for k, line in enumerate(lines[1:], 1) if json.loads(line)["t"] == 5.0)
    forged = json.loads(lines[i])
    assert forged["behaviour"] == "continue"
    forged.update(behaviour="stop", binding=["proximity"])
    lines[i] = json.dumps(forged)
    bad = tmp_path / "forged.jsonl"
    bad.write_text("\n".join(lines) + "\n")
    v = View(env, bad)
    o = v.overview()
    s = next(x for x in o["stretches"] if x["t_start"] == 5.0)
    assert (s["behaviour"], s["decided"], s["binding"]) == ("stop", "continue", [])
    assert any("t = 5 says decision 'stop'" in n for n in o["notes"])
    tick = v.tick(5.0)
    assert tick["behaviour"] == "continue" and tick["why"]["binding"] == [] and tick["notes"]


def test_the_margins_are_the_traces(forklift):
    env, path = forklift
    o = View(env, path).overview()
    recs = _lines(path)
    assert o["margins"]["t"] == [r["t"] for r in recs]                 # a short trace: every tick
    for c in o["constraints"]:
        assert o["margins"]["series"][c] == [m if m is None or isinstance(m, str) else pytest.approx(m, rel=1e-5)
                                             for m in (r["margins"][c] for r in recs)]
    kinds = {type(m).__name__ for c in o["constraints"] for m in o["margins"]["series"][c]}
    assert "str" in kinds and "float" in kinds          # this run has infinite margins ("Infinity", "-Infinity")


def test_thinning_keeps_both_sides_of_every_change():
    from certexplain.view.model import _thin
    samples = [(i / 10, "a" if (i // 997) % 2 else "b", {}) for i in range(20_000)]
    thinned = samples
    for _ in range(4):
        thinned = _thin(thinned)
    kept = {x[0] for x in thinned}
    changes = [i for i in range(1, len(samples)) if samples[i][1] != samples[i - 1][1]]
    assert all(samples[i][0] in kept and samples[i - 1][0] in kept for i in changes)
    assert samples[0][0] in kept and samples[-1][0] in kept and len(thinned) < 20_000 / 8 + 2 * len(changes) + 2
    assert [x[0] for x in thinned] == sorted(kept)


def test_the_stop_stretch_is_bound_by_proximity(forklift, crowd):
    for env, path in (forklift, crowd):
        stop = next(s for s in View(env, path).overview()["stretches"] if s["behaviour"] == "stop")
        assert stop["binding"] == ["proximity"]


def test_the_map_draws_every_member_where_the_state_has_it(crowd):
    env, path = crowd
    rec = open_trace(path, env).at(17)
    raw = next(r for r in _lines(path) if r["t"] == rec["t"])
    sc = scene(env, rec)
    expected = {f"workers[{w['id']}]": (w["x"], w["y"]) for w in raw["state"]["workers"]}
    expected |= {f"forklifts[{f['id']}]": (f["x"], f["y"]) for f in raw["state"]["forklifts"]}
    assert len(expected) == 4
    drawn = {e.entity: (e.x, e.y) for e in sc.entities if e.kind == "member"}
    assert drawn == expected
    robot = sc.get("robot")
    assert (robot.x, robot.y) == (raw["state"]["robot.x"], raw["state"]["robot.y"])
    ana = sc.get("workers[ana]")
    assert ana.distance == pytest.approx(math.hypot(5.0 - robot.x, 0.8 - robot.y))
    assert sc.get("workers[ana]").colour != sc.get("forklifts[f1]").colour     # one colour per collection
    x0, x1, y0, y1 = sc.bounds
    assert all(x0 < x < x1 and y0 < y < y1 for x, y in expected.values())


def test_the_occluder_is_drawn_while_perception_reports_one(forklift):
    env, path = forklift
    tr = open_trace(path, env)
    early, late = tr.at(5), tr.at(19)
    assert early["state"]["env.occluder"] == "none" and late["state"]["env.occluder"] == "forklift"
    assert "occluder" not in scene(env, early).names()
    occ = scene(env, late).get("occluder")
    assert (occ.x, occ.y) == (pytest.approx(late["state"]["robot.x"] + 4.0), pytest.approx(0.0))   # 4 m ahead, heading 0
    assert "forklift" in occ.label
    names = scene(env, late).names()
    assert {"robot", "human", "minimum separation d_min", "guidance zone (my right side)", "guide clearance"} <= set(names)


def test_target_draws_the_certified_counterfactual(crowd):
    env, path = crowd
    rec = open_trace(path, env).at(17)
    sc = scene(env, rec, target="continue")
    assert sc.counterfactual["status"] in ("optimal", "feasible")
    moved = [e for e in sc.entities if e.kind == "counterfactual"]
    assert moved and all(e.entity.startswith("counterfactual:") for e in moved)
    after = dict(rec["state"])
    members = {w["id"]: dict(w) for w in rec["state"]["workers"]}
    for e in moved:
        ident = re.match(r"counterfactual:workers\[(\w+)\]", e.entity).group(1)
        members[ident].update(x=e.x, y=e.y)
        assert (e.from_x, e.from_y) == (next(w["x"] for w in rec["state"]["workers"] if w["id"] == ident),
                                        next(w["y"] for w in rec["state"]["workers"] if w["id"] == ident))
    after["workers"] = list(members.values())
    robot = sc.get("robot")
    assert all(math.hypot(w["x"] - robot.x, w["y"] - robot.y) >= 1.5 - 1e-6 for w in after["workers"])
    assert env.decide(after).behaviour == "continue"


def test_a_what_if_answer_draws_the_moved_worker(crowd):
    env, path = crowd
    v = View(env, path)
    a = v.ask("tab", "what if she steps back?", t=18)
    assert a["intent"] == "what_if"
    e = next(x for x in a["scene"]["entities"] if x["entity"] == "what-if:workers[ana]")
    assert (e["x"], e["y"]) == (a["changes"]["workers[ana].x"]["to"], a["changes"]["workers[ana].y"]["to"])
    assert (e["from_x"], e["from_y"]) == (a["changes"]["workers[ana].x"]["from"], a["changes"]["workers[ana].y"]["from"])


def test_a_what_if_without_the_occluder_marks_it_gone(forklift):
    env, path = forklift
    a = View(env, path).ask("tab", "what if the forklift leaves?", t=19)
    assert a["changes"]["env.occluder"]["to"] == "none"
    gone = next(e for e in a["scene"]["entities"] if e["entity"] == "what-if:occluder")
    occ = next(e for e in a["scene"]["entities"] if e["entity"] == "occluder")
    assert (gone["x"], gone["y"]) == (occ["x"], occ["y"]) and "gone" in gone["label"]


def _plot_map(trace, spec, at, out, *extra) -> dict:
    r = subprocess.run([sys.executable, "-m", "certexplain", "plot", str(trace), "--out", str(out),
                        "--spec", str(spec), "--at", str(at), "--map", "--json", *extra],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_plot_map_draws_the_model_members_included(crowd, tmp_path):
    """The PNG holds each collection's colour (the old map drew the robot only), and its JSON
    names exactly the model's entities."""
    import matplotlib.image as mpimg
    env, path = crowd
    out = tmp_path / "m.png"
    info = _plot_map(path, CROWD, 17, out, "--target", "continue")
    sc = scene(env, open_trace(path, env).at(17), target="continue")
    assert info["entities"] == sc.names()
    assert set(info["points"]) == {"ana", "ben", "cai", "f1"}
    px = (mpimg.imread(out)[..., :3] * 255).round()
    for k in range(2):                                   # workers, forklifts
        rgb = [int(MEMBER[k][i:i + 2], 16) for i in (1, 3, 5)]
        assert ((abs(px - rgb) <= 2).all(axis=-1)).sum() > 100


def test_plot_map_keeps_its_json(forklift, tmp_path):
    env, path = forklift
    info = _plot_map(path, SHIPPED_CONSTRUCTION, 19, tmp_path / "f.png", "--target", "manual_follow")
    assert set(info) >= {"heading", "points", "zones", "counterfactual", "missing", "entities"}
    assert "occluder" in info["entities"] and "counterfactual:human" in info["entities"]
    assert [z["label"] for z in info["zones"]] == ["minimum separation d_min", "guidance zone (my right side)",
                                                   "guide clearance"]


@pytest.mark.parametrize("raw, message", [
    ({"present": "env.visibility"}, "bool or enum"),
    ({"present": "nope"}, "bool or enum"),
    ({"present": "env.occluder", "x": 1}, "both x and y"),
    ({"present": "env.occluder", "x": 1, "y": 2, "ahead": 3}, "exclude each other"),
    ({"present": "env.occluder", "ahead": "far"}, "occluder.ahead"),
    ({"present": "env.occluder", "colour": "red"}, "unknown key 'colour'"),
])
def test_a_bad_occluder_entry_is_named(raw, message):
    spec = certexplain.load(SHIPPED_CONSTRUCTION).spec
    with pytest.raises(ValueError, match=re.escape(message)):
        parse_map(spec, {"robot": {"x": "robot.x", "y": "robot.y"}, "occluder": raw})


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.ids, self.data, self._in = [], set(), None, False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if "id" in a:
            self.ids.add(a["id"])
        self._in = a.get("id") == "certexplain-data"

    def handle_data(self, data):
        if self._in:
            self.data = (self.data or "") + data

    def handle_endtag(self, tag):
        self._in = False


def test_static_page_is_one_self_contained_file(forklift, tmp_path):
    env, path = forklift
    out = tmp_path / "incident.html"
    r = subprocess.run([sys.executable, "-m", "certexplain", "view", str(SHIPPED_CONSTRUCTION), str(path),
                        "--static", str(out), "--json"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    p = _Page()
    p.feed(text)
    assert not [a for t, a in p.tags if t in ("script", "img", "iframe") and "src" in a]
    assert not [a for t, a in p.tags if t == "link"]
    assert set(re.findall(r"https?://[^\s\"'<>]+", text)) <= {"http://www.w3.org/2000/svg"}
    assert {"timeline", "why", "map", "margins"} <= p.ids and "ask" not in p.ids and "answers" not in p.ids
    data = json.loads(p.data)
    assert data["mode"] == "static"
    stretches = data["overview"]["stretches"]
    assert [s["behaviour"] for s in stretches] == [r["behaviour"] for r in _changes(path)]
    stop = next(i for i, s in enumerate(stretches) if s["behaviour"] == "stop")
    tick = data["ticks"][str(stop)]
    assert tick["why"]["binding"] == ["proximity"] and tick["t"] == stretches[stop]["t_start"]
    assert tick["why"]["text"] == env.why(open_trace(path, env).at(tick["t"])["state"]).text
    assert json.loads(r.stdout)["stretches"] == len(stretches)


def test_static_refuses_to_overwrite_someone_elses_file(forklift, tmp_path):
    env, path = forklift
    other = tmp_path / "notes.html"
    other.write_text("<p>my notes</p>")
    r = subprocess.run([sys.executable, "-m", "certexplain", "view", str(SHIPPED_CONSTRUCTION), str(path),
                        "--static", str(other)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "not a certexplain page" in r.stderr and "Traceback" not in r.stderr
    assert other.read_text() == "<p>my notes</p>"


def test_the_embedded_data_cannot_close_its_script(forklift):
    from certexplain.view.page import page
    env, path = forklift
    o = dict(View(env, path).overview(), trace="</script><script>alert(1)</script>{{script}}")
    text = page(o, {})
    assert text.count("</script>") == 2 and "alert(1)</script>" not in text
    body = text.split('id="certexplain-data">', 1)[1].split("</script>", 1)[0]
    assert json.loads(body)["overview"]["trace"] == o["trace"]
