"""Collections end to end: fail-safe member lists, explanations that name members,
counterfactuals checked against a closed-form optimum, check and prove over every member
count, the SMT-LIB export and the shipped multi-human SSM certificate."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import certexplain
from certexplain.cli import main
from certexplain.verify import certificate
from certexplain.verify.check import check
from certexplain.verify.prove import prove
from certexplain.verify.solvers import run
from conftest import ROOT, SPECS

CROWD = ROOT / "benchmarks" / "envelopes" / "crowd.toml"
D_MIN, NEAR, CROWD_MAX = 1.5, 3.0, 2

PAIR = """
[envelope]
id = "pair-test"
version = "1.0.0"

[state.robot]
x = { type = "real", unit = "m", range = [-10, 10] }

[collections.workers]
max = MAX
[collections.workers.vars]
x = { type = "real", unit = "m", range = [-10, 10], actionable = true }

[constraints.two_spotters]
holds = "count(abs(w.x - robot.x) <= 5 for w in workers) >= 2"

[constraints.clear]
holds = "all(abs(w.x - robot.x) >= 1 for w in workers)"

[behaviours]
lift = { requires = ["two_spotters", "clear"], fallback = "stop" }
stop = { requires = [], terminal = true }

[policy]
nominal = "lift"

[[properties]]
id = "lift-means-clear"
claim = "implies(decision == 'lift', all(abs(w.x - robot.x) >= 1 for w in workers))"

[[properties]]
id = "at-most-one-near"
claim = "count(abs(w.x - robot.x) <= 2 for w in workers) <= 1"
"""


@pytest.fixture(scope="module")
def crowd():
    return certexplain.load(CROWD)


def pair(tmp_path: Path, n: int):
    p = tmp_path / f"pair{n}.toml"
    p.write_text(PAIR.replace("MAX", str(n)))
    return certexplain.load(p)


def cell(*members, forklifts=()) -> dict:
    return {"robot.x": 0.0, "robot.y": 0.0,
            "workers": [{"id": f"w{i}", "x": x, "y": y} for i, (x, y) in enumerate(members, 1)],
            "forklifts": list(forklifts)}


# fail-safe member lists -----------------------------------------------------------------
FAR = {"x": 9.0, "y": 9.0}


@pytest.mark.parametrize("workers, variable, says", [
    ([{"id": f"w{i}", **FAR} for i in range(9)], "workers", "more than max = 8"),
    ([{"id": "w1", **FAR}, {"id": "w1", "x": 8.0, "y": 8.0}], "workers", "two members"),
    ([{"id": "w1", "x": 9.0}], "workers[w1].y", "missing"),
    ([{"id": "w1", "x": "far", "y": 9.0}], "workers[w1].x", "expected a number"),
    ([{"id": "w1", "x": math.nan, "y": 9.0}], "workers[w1].x", "NaN"),
    ([{"id": "7", **FAR}], "workers", "not a number"),
    (5, "workers", "expected a list"),
    (None, "workers", "missing"),
])
def test_a_bad_member_list_fails_safe_and_is_named(crowd, workers, variable, says):
    state = {"robot.x": 0.0, "robot.y": 0.0, "forklifts": []}
    if workers is not None:
        state["workers"] = workers
    assert crowd.decide({**state, "workers": [{"id": "w1", **FAR}]}).behaviour == "full"
    d = crowd.decide(state)
    assert d.behaviour == "stop"
    errs = {e["variable"]: e for e in d.input_errors}
    assert variable in errs and says in errs[variable]["problem"]
    assert "clearance" in errs[variable]["constraints"]


def test_a_bad_forklift_list_violates_only_what_reads_forklifts(crowd):
    d = crowd.decide({**cell((9.0, 9.0)), "forklifts": "x"})
    assert [e["constraints"] for e in d.input_errors] == [["forks"]]
    assert d.behaviour == "stop"                  # forks is required by full and slow


def test_flat_keys_by_id_and_by_position_read_as_member_lists(crowd):
    by_id = crowd.decide({"robot.x": 0, "robot.y": 0, "workers[w1].x": 0.5, "workers[w1].y": 0.1,
                          "workers[w2].x": 5, "workers[w2].y": 5})
    by_pos = crowd.decide({"robot.x": 0, "robot.y": 0, "workers[0].x": 0.5, "workers[0].y": 0.1,
                           "workers[1].x": 5, "workers[1].y": 5})
    assert by_id.behaviour == by_pos.behaviour == "stop"   # 0.6 m < d_slow
    assert crowd.decide(cell((0.5, 0.1), (5, 5))).behaviour == "stop"


def test_quantifiers_over_no_members(crowd):
    d = crowd.decide(cell())
    assert d.behaviour == "full" and d.margins["clearance"] == math.inf


# explanations name members ----------------------------------------------------------------
def test_why_names_the_violating_members_and_the_binding_one(crowd):
    s = cell((0.2, 1.0), (5.0, 1.0), (-0.9, 0.4))
    w = crowd.why(s)
    assert w.behaviour == "slow"
    assert w.members["clearance"] == ["w1", "w3"]          # w2 is 6 m away
    assert "w1 is 1.2 m away" in w.text                    # the smallest margin binds
    n = crowd.why_not(s, "full")
    assert n.members["clearance"] == ["w1", "w3"]
    assert "w1 is 1.2 m away" in n.text


# counterfactuals against a closed form ------------------------------------------------------
def closed_form(members) -> tuple[float, set[str]]:
    """The l1 optimum of the crowd envelope without forklifts: each worker pays its deficit
    to d_min (stepping straight away from the robot), and all but CROWD_MAX of the workers
    within NEAR pay to leave it instead, the cheapest extra first."""
    seps = {f"w{i}": abs(x) + abs(y) for i, (x, y) in enumerate(members, 1)}
    stay = {w: max(0.0, D_MIN - s) for w, s in seps.items()}
    near = [w for w, s in seps.items() if s <= NEAR]
    extra = sorted(near, key=lambda w: (NEAR - seps[w]) - stay[w])
    leave = set(extra[:max(0, len(near) - CROWD_MAX)])
    cost = sum(NEAR - seps[w] if w in leave else stay[w] for w in seps)
    return cost, {w for w in seps if w in leave or stay[w] > 0}


def test_two_of_five_workers_move_and_the_optimum_is_proved(crowd):
    s = cell((0.7, 0.3), (-0.4, 0.9), (6, 1), (-7, 2), (3, -8))
    a = crowd.counterfactual(s, "full")
    opt, moved = closed_form([(0.7, 0.3), (-0.4, 0.9), (6, 1), (-7, 2), (3, -8)])
    assert a.status == "optimal" and moved == {"w1", "w2"}
    assert a.lower_bound <= opt + 1e-9 and opt - 1e-9 <= a.cost <= opt + 1e-3
    assert {k.split("]")[0] + "]" for k in a.changes} == {"workers[w1]", "workers[w2]"}
    assert crowd.decide(a.state).behaviour == "full"
    assert [m["id"] for m in a.state["workers"]] == ["w1", "w2", "w3", "w4", "w5"]


POS = st.floats(-4.0, 4.0).map(lambda v: round(v, 2))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(POS, POS), min_size=1, max_size=5))
def test_counterfactual_over_min_and_count_matches_the_closed_form(members):
    env = certexplain.load(CROWD)
    a = env.counterfactual(cell(*members), "full", timeout=20)
    opt, _ = closed_form(members)
    if opt == 0 and env.decide(cell(*members)).behaviour == "full":
        assert a.cost == 0
        return
    assert a.status == "optimal", a.reason
    assert a.lower_bound <= opt + 1e-6 and opt - 1e-6 <= a.cost <= opt + 1e-3 * len(members)
    assert env.decide(a.state).behaviour == "full"


def test_the_l0_counterfactual_moves_as_few_members_as_the_count_needs(crowd):
    s = cell((2, 0), (0, 2.5), (-2.8, 0), (0, -1.8), (9, 9),
             forklifts=[{"id": "f1", "x": 9, "y": 7, "moving": True}])
    assert crowd.decide(s).behaviour == "slow"             # four workers within 3 m
    a = crowd.counterfactual(s, "full", metric="l0")
    assert a.status == "optimal" and a.cost == 2
    assert crowd.decide(a.state).behaviour == "full"


# check and prove over every member count ---------------------------------------------------
def test_check_finds_a_behaviour_that_needs_more_members_than_max(tmp_path):
    one = {f.check: f.subject for f in check(pair(tmp_path, 1)).findings}
    assert one.get("unreachable_behaviour") == "lift"
    two = {f.check: f.subject for f in check(pair(tmp_path, 2)).findings}
    assert "unreachable_behaviour" not in two


def test_prove_covers_every_count_and_refutes_with_members(tmp_path):
    r1 = {o.obligation.id: o for o in prove(pair(tmp_path, 1)).outcomes}
    assert r1["at-most-one-near"].status == "proved"       # true with at most one worker
    env = pair(tmp_path, 2)
    r2 = {o.obligation.id: o for o in prove(env).outcomes}
    assert r2["lift-means-clear"].status == "proved"
    bad = r2["at-most-one-near"]
    assert bad.status == "refuted" and bad.confirmed
    ws = bad.counterexample["state"]["workers"]
    assert len(ws) == 2
    x = bad.counterexample["state"]["robot.x"]
    assert all(abs(w["x"] - x) <= 2 for w in ws)


def test_the_smtlib_export_of_a_collection_decides_with_both_solvers(crowd, capsys):
    assert main(["export", str(CROWD), "--format", "smtlib"]) == 0
    text = capsys.readouterr().out
    assert "|workers.count|" in text and "|workers[7].x|" in text
    # three workers at 1 m leave `clearance` false; with none present it holds
    for n, expect in ((3, "unsat"), (0, "sat")):
        q = text + "(assert |domain|)\n" + f"(assert (= |workers.count| {n}))\n" + \
            "(assert (= |robot.x| 0.0))(assert (= |robot.y| 0.0))" + "".join(
            f"(assert (= |workers[{i}].x| 1.0))(assert (= |workers[{i}].y| 0.0))" for i in range(8)
        ) + "(assert |holds.clearance|)\n(check-sat)\n"
        got = {k: r.result for k, r in run(("z3", "cvc5"), q, 10000).items()}
        assert got == {"z3": expect, "cvc5": expect}, (n, got)


def test_the_multi_human_ssm_certificate_verifies():
    env = certexplain.load(SPECS / "ssm_multi_human.toml")
    v = certificate.verify(ROOT / "proofs" / env.id, timeout_ms=60000)
    assert v.ok, v.text()


def test_the_multi_human_ssm_stops_for_the_closest_human_and_only_them():
    env = certexplain.load(SPECS / "ssm_multi_human.toml")
    far = {"id": "h2", "x": 6.0, "y": 0.0, "speed": 0.0}
    s = {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 1.0,
         "humans": [{"id": "h1", "x": 0.9, "y": 0.0, "speed": 0.0}, far]}
    d = env.decide(s)
    assert d.behaviour == "protective_stop"                # 0.9 m < 0.998 m human margin
    assert env.why(s).members["ssm"] == ["h1"]
    assert env.decide({**s, "humans": [far]}).behaviour == "full_speed"
    assert env.decide({k: v for k, v in s.items() if k != "humans"}).behaviour == "protective_stop"
    assert env.decide({**s, "humans": []}).behaviour == "full_speed"


# dialogue --------------------------------------------------------------------------------
def _ask(tmp_path, capsys, state: dict, question: str) -> dict:
    p = tmp_path / "state.json"
    p.write_text(json.dumps(state))
    assert main(["ask", str(SPECS / "ssm_multi_human.toml"), "--state", str(p), question, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


SSM_CELL = {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 1.0,
            "humans": [{"id": "ana", "x": 0.9, "y": 0.0, "speed": 0.0},
                       {"id": "ben", "x": 6.0, "y": 0.0, "speed": 0.0},
                       {"id": "cai", "x": 0.0, "y": -1.1, "speed": 0.0}]}


def test_who_is_too_close_names_the_members_by_id(tmp_path, capsys):
    a = _ask(tmp_path, capsys, SSM_CELL, "who is too close?")
    assert a["intent"] == "who"
    assert a["answer"].startswith("Ana and cai: keep 1.20 m from me at this speed (ana is 0.90 m away)")
    assert "ben" not in a["answer"]
    alone = {**SSM_CELL, "humans": SSM_CELL["humans"][1:2]}
    assert _ask(tmp_path, capsys, alone, "which human is too close?")["answer"].startswith("Nobody")


def test_why_did_you_stop_for_her_speaks_of_the_binding_member(tmp_path, capsys):
    a = _ask(tmp_path, capsys, SSM_CELL, "why did you stop for her?")
    assert a["intent"] == "why" and "ana is 0.90 m away" in a["answer"] and "?" not in a["answer"]


CROWD_SITE = {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.5, "env.visibility": 0.9,
              "workers": [{"id": "ana", "x": 1.0, "y": 0.0}, {"id": "ben", "x": 0.0, "y": -1.2},
                          {"id": "cai", "x": 8.0, "y": 3.0}],
              "forklifts": [{"id": "f1", "x": 0.5, "y": -2.5, "moving": True}]}


def _ask_site(tmp_path, capsys, question: str, state=CROWD_SITE) -> dict:
    p = tmp_path / "site.json"
    p.write_text(json.dumps(state))
    assert main(["ask", str(SPECS / "construction-crowd.toml"), "--state", str(p), question, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("question, moved", [
    ("what if ana steps back?", "ana"),                            # by id
    ("what if the worker by the forklift steps back?", "ben"),     # nearest a forklift member
    ("what if she steps back?", "ana"),                            # the binding member
])
def test_what_if_a_member_steps_back_moves_that_member(tmp_path, capsys, question, moved):
    a = _ask_site(tmp_path, capsys, question)
    assert a["intent"] == "what_if"
    keys = {k.split("]")[0] + "]" for k in a["changes"]}
    assert keys == {f"workers[{moved}]"}
    env = certexplain.load(SPECS / "construction-crowd.toml")
    m = next(w for w in CROWD_SITE["workers"] if w["id"] == moved)
    after = {k.rsplit(".", 1)[1]: v["to"] for k, v in a["changes"].items()}
    x, y = after.get("x", m["x"]), after.get("y", m["y"])
    assert math.hypot(x, y) == pytest.approx(math.hypot(m["x"], m["y"]) + 1.0, abs=1e-6)
    assert env.decide(CROWD_SITE).behaviour == "stop"


@pytest.mark.parametrize("question, moved, distance", [
    ("what if ana were 3 m away?", "ana", 3.0),                     # by id
    ("what if the worker by the forklift were 2.5 m away?", "ben", 2.5),
    ("what if she were 2 m from you?", "ana", 2.0),                 # the binding member
])
def test_what_if_a_member_were_some_metres_away_moves_that_member_radially(
        tmp_path, capsys, question, moved, distance):
    a = _ask_site(tmp_path, capsys, question)
    assert a["intent"] == "what_if"
    assert {k.split("]")[0] + "]" for k in a["changes"]} == {f"workers[{moved}]"}
    m = next(w for w in CROWD_SITE["workers"] if w["id"] == moved)
    after = {k.rsplit(".", 1)[1]: v["to"] for k, v in a["changes"].items()}
    x, y = after.get("x", m["x"]), after.get("y", m["y"])
    assert math.hypot(x, y) == pytest.approx(distance, abs=1e-6)
    assert x * m["y"] - y * m["x"] == pytest.approx(0.0, abs=1e-9)   # along its bearing
    env = certexplain.load(SPECS / "construction-crowd.toml")
    moved_state = {**CROWD_SITE, "workers": [{**w, "x": x, "y": y} if w["id"] == moved else w
                                             for w in CROWD_SITE["workers"]]}
    assert env.decide(moved_state).behaviour == "stop"          # the other one is still close
    assert "I would stay in protective stop mode" in a["answer"] and not a["feasible"]


def test_what_if_the_only_close_worker_were_away_lets_the_robot_go(tmp_path, capsys):
    alone = {**CROWD_SITE, "workers": [CROWD_SITE["workers"][0], CROWD_SITE["workers"][2]],
             "forklifts": []}
    a = _ask_site(tmp_path, capsys, "what if ana were 3 m away?", alone)
    assert a["changes"] == {"workers[ana].x": {"from": 1.0, "to": 3.0}}
    env = certexplain.load(SPECS / "construction-crowd.toml")
    there = {**alone, "workers": [{"id": "ana", "x": 3.0, "y": 0.0}, alone["workers"][1]]}
    assert env.decide(there).behaviour == "continue"
    assert a["feasible"] and "switch from protective stop to full speed" in a["answer"]
    a = _ask_site(tmp_path, capsys, "what if the worker were 3 m away?", alone)
    assert a["answer"] == "Which one do you mean: ana or cai?"
    a = _ask_site(tmp_path, capsys, "what if ana were 100 m away?", alone)
    assert "outside its range" in a["answer"] and not a.get("changes")


def test_the_worker_is_ambiguous_when_several_are_present(tmp_path, capsys):
    a = _ask_site(tmp_path, capsys, "what if the worker steps back?")
    assert a["answer"] == "Which one do you mean: ana, ben or cai?"
    one = {**CROWD_SITE, "workers": CROWD_SITE["workers"][:1]}
    a = _ask_site(tmp_path, capsys, "what if the worker steps back?", one)
    assert set(a["changes"]) <= {"workers[ana].x", "workers[ana].y"} and a["changes"]


def test_the_crowded_site_scenario_stops_for_ana_and_talks_about_her(tmp_path, capsys):
    out = tmp_path / "t.jsonl"
    assert main(["simulate", str(SPECS / "construction-crowd.toml"), str(ROOT / "scenarios" / "crowded_site.toml"),
                 "--trace", str(out), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    text = json.dumps(got)
    assert "Ana: keep 1.5 m between us (ana is 0.8 m away)" in text
    assert "I would switch from protective stop to full speed" in text
    rows = [json.loads(line) for line in out.read_text().splitlines() if line.strip()]
    seen = [r.get("behaviour") for r in rows if "behaviour" in r]
    assert {"continue", "slow", "stop"} <= set(seen)


# ssm_multi_human takes about a minute (its Euclidean pairs): the slow tier; .ci/run checks it too
@pytest.mark.parametrize("name", ["construction-crowd.toml",
                                  pytest.param("ssm_multi_human.toml", marks=pytest.mark.slow)])
def test_the_new_specs_are_consistent(name):
    # 60 s per question: on a loaded machine the multi-human property question (4 s alone)
    # came back inconclusive at the default 10 s
    r = check(certexplain.load(SPECS / name), timeout_ms=60000)
    assert not [f for f in r.findings if f.severity == "error"]


def test_the_construction_crowd_certificate_verifies():
    env = certexplain.load(SPECS / "construction-crowd.toml")
    v = certificate.verify(ROOT / "proofs" / env.id, timeout_ms=60000)
    assert v.ok, v.text()


def test_far_members_are_not_moved_sideways():
    """linf leaves every coordinate free up to the largest move, and IPOPT moves them all;
    the answer puts back each one that need not change (the far humans stay put)."""
    from pathlib import Path
    ssm = certexplain.load(Path(__file__).resolve().parent.parent / "specs" / "ssm_multi_human.toml")
    h = {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.2,
         "humans": [{"id": f"h{i}", "x": x, "y": y, "speed": 0.0} for i, (x, y) in
                    enumerate([(0.6, 0.3), (-0.5, 0.6), (4, 4), (-5, 2), (3, -6)], 1)]}
    a = ssm.counterfactual(h, "full_speed", metric="linf", timeout=5)
    assert a.status == "optimal"
    moved = {k.split("]")[0] + "]" for k in a.changes if k.startswith("humans")}
    assert moved == {"humans[h1]", "humans[h2]"}
    assert ssm.decide(a.state).behaviour == "full_speed"
