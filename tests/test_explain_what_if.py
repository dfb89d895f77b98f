"""What-if and the four commands: re-evaluation under the same P, refusal to assign P,
exit 2 with the valid names for questions about things the spec does not have."""
from __future__ import annotations

import json

import pytest

from certexplain.cli import main
from certexplain.errors import QueryError
from conftest import COBOT, CONSTRUCTION, COBOT_BASE, CONSTRUCTION_BASE


def test_paper_step_back_re_evaluates_under_same_p(construction):
    close = dict(CONSTRUCTION_BASE, **{"human.x": 1.0})
    before = {p: v.value for p, v in construction.spec.parameters.items()}
    a = construction.what_if(close, {"human.x": 2.0}, target="continue")
    assert a.before == "stop" and a.decision.behaviour == "continue"
    assert a.target_permitted is True and a.counterfactual is None
    assert {p: v.value for p, v in construction.spec.parameters.items()} == before
    assert a.decision.margins["proximity"] == pytest.approx(0.5)
    j = a.to_json()
    for key in ("decision", "target", "target_permitted", "counterfactual"):
        assert key in j
    assert j["decision"]["behaviour"] == "continue"


def test_not_far_enough_gives_counterfactual_from_s_prime(construction):
    close = dict(CONSTRUCTION_BASE, **{"human.x": 0.5})
    a = construction.what_if(close, ["human.x+=0.5"], target="continue")
    assert a.state["human.x"] == 1.0 and a.target_permitted is False
    cf = a.counterfactual
    assert cf.status == "optimal" and cf.changes["human.x"]["from"] == 1.0
    assert cf.cost == pytest.approx(0.5, abs=1e-4)


def test_what_if_guide_manually(construction):
    """The paper's 'what if I guide you past it manually': right side, within 1 m, guiding."""
    s = dict(CONSTRUCTION_BASE, **{"env.visibility": 0.3, "robot.speed": 0.2, "human.x": 3.0})
    a = construction.what_if(s, ["human.side=right", "human.guiding=true", "human.x=0.8"],
                             request="manual_follow", target="manual_follow")
    assert a.decision.behaviour == "manual_follow" and a.target_permitted


def test_assigning_p_is_refused(construction):
    with pytest.raises(QueryError, match="certified"):
        construction.what_if(CONSTRUCTION_BASE, {"P.d_min": 1.0})
    with pytest.raises(QueryError, match="certified"):
        construction.what_if(CONSTRUCTION_BASE, ["P.d_min=1.0"])


def test_unknown_names_are_listed(construction):
    with pytest.raises(QueryError, match="human.x, human.y"):
        construction.what_if(CONSTRUCTION_BASE, {"human.z": 1.0})
    with pytest.raises(QueryError, match="continue, slow, pause"):
        construction.what_if(CONSTRUCTION_BASE, {"human.x": 1.0}, target="fly")
    with pytest.raises(QueryError, match="left, right"):
        construction.what_if(CONSTRUCTION_BASE, ["human.side=up"])
    with pytest.raises(QueryError, match="range"):
        construction.what_if(CONSTRUCTION_BASE, ["human.x+=100"])


# -- command line -----------------------------------------------------------------------
@pytest.fixture
def cobot_state(tmp_path):
    def make(**over):
        p = tmp_path / "s.json"
        p.write_text(json.dumps(dict(COBOT_BASE, **{k.replace("__", "."): v for k, v in over.items()})))
        return str(p)
    return make


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_json(capsys, cobot_state):
    spec, s = str(COBOT), cobot_state(human__gap=1.0)
    rc, out, _ = run(capsys, "why", spec, "--state", s, "--json")
    j = json.loads(out)
    assert rc == 0 and j["behaviour"] == "creep" and j["binding"] == ["wide"]
    assert j["constraints"]["wide"]["thresholds"] == {"P.gap_full": 1.6}
    assert j["sufficient_reason"] == {"human.gap": 1.0, "env.tracking": 0.9}
    rc, out, _ = run(capsys, "why-not", spec, "--state", s, "--behaviour", "fast", "--json")
    j = json.loads(out)
    assert rc == 0 and j["fixable"] is True and j["blocking_cores"] == []
    rc, out, _ = run(capsys, "counterfactual", spec, "--state", s, "--target", "fast", "--json", "--k", "2")
    j = json.loads(out)
    assert rc == 0 and j["status"] == "optimal" and j["changes"] == {"human.gap": {"from": 1.0, "to": 1.6}}
    rc, out, _ = run(capsys, "what-if", spec, "--state", s, "--set", "human.gap+=0.1", "--target",
                     "fast", "--json")
    j = json.loads(out)
    assert rc == 0 and j["target_permitted"] is False
    assert j["counterfactual"]["cost"] == pytest.approx(0.5, abs=1e-6)


def test_cli_text(capsys, cobot_state):
    spec, s = str(COBOT), cobot_state(human__gap=1.0)
    rc, out, _ = run(capsys, "counterfactual", spec, "--state", s, "--target", "fast")
    assert rc == 0 and "human.gap: 1.0 -> 1.6" in out and "optimal" in out
    rc, out, _ = run(capsys, "why", spec, "--state", s)
    assert rc == 0 and "wide" in out and "1.6" in out


@pytest.mark.parametrize("argv,needle", [
    (["what-if", "SPEC", "--state", "S", "--set", "P.track_min=0.5"], "certified"),
    (["what-if", "SPEC", "--state", "S", "--set", "human.speed=1"], "human.gap, human.area"),
    (["why-not", "SPEC", "--state", "S", "--behaviour", "sprint"], "fast, creep"),
    (["counterfactual", "SPEC", "--state", "S", "--target", "sprint"], "fast, creep"),
    (["why", "SPEC", "--state", "S", "--request", "sprint"], "fast, creep"),
    (["counterfactual", "SPEC", "--state", "S", "--target", "fast", "--k", "0"], "--k"),
])
def test_cli_bad_questions_exit_2(capsys, cobot_state, argv, needle):
    argv = [str(COBOT) if a == "SPEC" else cobot_state() if a == "S" else a for a in argv]
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and needle in err and "Traceback" not in err


def test_cli_construction_what_if_text(capsys, tmp_path):
    p = tmp_path / "s.json"
    p.write_text(json.dumps(dict(CONSTRUCTION_BASE, **{"human.x": 1.0})))
    rc, out, _ = run(capsys, "what-if", str(CONSTRUCTION), "--state", str(p), "--set", "human.x=2",
                     "--target", "continue")
    assert rc == 0 and "continue instead of stop" in out and "same certified parameters" in out


def test_paper_guide_me_past_it(construction):
    """'What if I guide you past it manually?' - 'If you remain within one meter on my
    right side, I can switch to manual-follow': the counterfactual from S' brings the
    guide to within P.guide_radius, keeps P.guide_min, and changes nothing else."""
    s = dict(CONSTRUCTION_BASE, **{"human.x": 2.0, "human.y": 1.0, "robot.speed": 0.2,
                                   "env.visibility": 0.35, "env.occluder": "forklift"})
    a = construction.what_if(s, ["human.guiding=true", "human.side=right"], request="manual_follow",
                             target="manual_follow", k=2)
    assert a.target_permitted is False
    cf = a.counterfactual
    assert cf.status == "optimal" and set(cf.changes) <= {"human.x", "human.y"}
    sep = construction.values(cf.state)["separation"]
    assert 0.5 <= sep <= 1.0
    assert construction.decide(cf.state, request="manual_follow").behaviour == "manual_follow"
    assert cf.alternatives and cf.alternatives[0].cost >= cf.cost
