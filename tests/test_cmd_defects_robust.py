"""Issue 21: counterfactuals and what-if on a spec with declared uncertainty answer for the
controller that runs - over the boxes of the readings - by default (`--exact` asks for
point readings), and what-if judges with the controller's decision only."""
from __future__ import annotations

import json

import pytest

import certexplain
from certexplain.cli import main
from certexplain.errors import QueryError
from conftest import CONSTRUCTION_BASE, ENVELOPES, SHIPPED_CONSTRUCTION

CRAWL = ENVELOPES / "crawl_noisy.toml"      # lidar.front +- 0.05 m; crawl needs 0.5 m
CLOSE = {"lidar.front": 0.4, "cart.speed": 0.0}


@pytest.fixture(scope="module")
def crawl():
    return certexplain.load(CRAWL)


@pytest.fixture(scope="module")
def shipped():
    return certexplain.load(SHIPPED_CONSTRUCTION)


def _permits(env, state, b) -> bool:
    d = env.decide(state)
    return all(d.margins[c] >= 0 for c in env.spec.behaviours[b].requires)


def test_counterfactual_is_robust_by_default(crawl):
    a = crawl.counterfactual(CLOSE, "crawl")
    # by hand: the whole box [x - 0.05, x + 0.05] must clear 0.5 m, so x >= 0.55
    assert a.status == "optimal"
    assert a.state["lidar.front"] == pytest.approx(0.55, abs=1e-4)
    assert a.cost == pytest.approx(0.15, abs=1e-4)
    assert _permits(crawl, a.state, "crawl")
    assert crawl.decide(a.state).behaviour == "crawl"
    assert a.to_json()["robust"] is True


def test_robust_keyword_still_accepted(crawl):
    a = crawl.counterfactual(CLOSE, "crawl", robust=True)
    assert a.state["lidar.front"] == pytest.approx(0.55, abs=1e-4)


def test_exact_asks_for_point_readings(crawl):
    a = crawl.counterfactual(CLOSE, "crawl", exact=True)
    assert a.state["lidar.front"] == pytest.approx(0.5, abs=1e-4)
    assert a.cost == pytest.approx(0.1, abs=1e-4)
    # which the robust controller still halts on: that is what --exact asks for
    assert crawl.decide(a.state).behaviour == "halt"
    assert crawl.counterfactual(CLOSE, "crawl", robust=False).state == a.state
    with pytest.raises(QueryError):
        crawl.counterfactual(CLOSE, "crawl", exact=True, robust=True)


def test_cli_counterfactual_default_exact_and_robust(crawl, tmp_path, capsys):
    st = tmp_path / "s.json"
    st.write_text(json.dumps(CLOSE))
    outs = {}
    for flag in ([], ["--robust"], ["--exact"]):
        assert main(["counterfactual", str(CRAWL), "--state", str(st), "--target", "crawl",
                     "--json", *flag]) == 0
        outs[tuple(flag)] = json.loads(capsys.readouterr().out)
    assert outs[()]["state"]["lidar.front"] == pytest.approx(0.55, abs=1e-4)
    assert outs[("--robust",)]["state"] == outs[()]["state"]
    assert outs[("--exact",)]["state"]["lidar.front"] == pytest.approx(0.5, abs=1e-4)
    assert main(["counterfactual", str(CRAWL), "--state", str(st), "--target", "crawl",
                 "--robust", "--exact"]) == 2


def test_why_not_pointer_leads_to_a_state_the_controller_permits(crawl):
    w = crawl.why_not(CLOSE, "crawl")
    assert w.permitted is False and w.fixable is True
    a = crawl.counterfactual(CLOSE, w.counterfactual["target"])
    assert _permits(crawl, a.state, "crawl")


def test_construction_counterfactual_robust_by_default(shipped):
    """The worker 1.55 m ahead (+- 0.1 m): the robust controller stops; the default
    counterfactual is for it (x - 0.1 >= 1.5, so x = 1.6), re-checked by its decision."""
    s = dict(CONSTRUCTION_BASE, **{"human.x": 1.55})
    assert shipped.decide(s).behaviour == "stop"
    a = shipped.counterfactual(s, "continue")
    assert a.status == "optimal"
    assert a.state["human.x"] == pytest.approx(1.6, abs=1e-4)
    assert shipped.decide(a.state).behaviour == "continue"
    e = shipped.counterfactual(s, "continue", exact=True)
    assert e.status == "optimal" and e.changes == {}          # 1.55 >= 1.5 at the point


def test_what_if_with_the_exact_suggestion_is_not_contradictory(crawl):
    """The defect: what-if at 0.5 said both "crawl would still not be permitted" and
    "crawl is already permitted: nothing needs to change"."""
    a = crawl.what_if(CLOSE, {"lidar.front": 0.5}, target="crawl")
    assert crawl.decide({**CLOSE, "lidar.front": 0.5}).behaviour == "halt"
    assert a.target_permitted is False
    assert "already permitted" not in a.text
    cf = a.counterfactual
    assert cf.status == "optimal" and cf.changes
    assert cf.state["lidar.front"] == pytest.approx(0.55, abs=1e-4)
    assert _permits(crawl, cf.state, "crawl")


def test_what_if_judges_with_the_controller(crawl):
    for x in (0.3, 0.5, 0.549, 0.55, 0.56, 0.9, 1.2):
        a = crawl.what_if(CLOSE, {"lidar.front": x}, target="crawl")
        assert a.target_permitted is _permits(crawl, {**CLOSE, "lidar.front": x}, "crawl")
        assert a.decision.behaviour == crawl.decide({**CLOSE, "lidar.front": x}).behaviour
        if not a.target_permitted:
            assert a.counterfactual.changes and "already permitted" not in a.text


def test_what_if_on_the_shipped_construction_spec(shipped):
    s = dict(CONSTRUCTION_BASE, **{"human.x": 1.55})
    cf = shipped.counterfactual(s, "continue", exact=True, k=1)
    a = shipped.what_if(s, {"human.x": 1.58}, target="continue")
    assert a.target_permitted is False and "already permitted" not in a.text
    assert shipped.decide(a.counterfactual.state).behaviour == "continue"
    b = shipped.what_if(s, {"human.x": 1.61}, target="continue")
    assert b.target_permitted is True and b.decision.behaviour == "continue"
    assert cf.status == "optimal"


def test_construction_step_back_over_the_box_closed_form(shipped):
    """human (1.0, 0.3) +- 0.1: the box's nearest corner is (x - 0.1, 0.2), so stepping back
    needs x - 0.1 >= sqrt(1.5^2 - 0.2^2); stepping aside y - 0.1 >= sqrt(1.5^2 - 0.9^2)."""
    import math
    s = dict(CONSTRUCTION_BASE, **{"human.x": 1.0, "human.y": 0.3})
    a = shipped.counterfactual(s, "continue", k=2)
    x = 0.1 + math.sqrt(1.5 ** 2 - 0.2 ** 2)
    assert a.status == "optimal" and list(a.changes) == ["human.x"]
    assert a.state["human.x"] == pytest.approx(x, abs=1e-4)
    assert a.state["human.x"] >= x                      # rounded away from the boundary
    assert shipped.decide(a.state).behaviour == "continue"
    alt = a.alternatives[0]
    assert list(alt.changes) == ["human.y"]
    assert alt.state["human.y"] == pytest.approx(0.1 + math.sqrt(1.5 ** 2 - 0.9 ** 2), abs=1e-4)
    assert shipped.decide(alt.state).behaviour == "continue"
    e = shipped.counterfactual(s, "continue", exact=True)
    assert e.state["human.x"] == pytest.approx(math.sqrt(1.5 ** 2 - 0.3 ** 2), abs=1e-4)


def test_recheck_withdraws_a_state_the_controller_does_not_permit(crawl):
    """The guard every robust answer passes: the point answer (0.5 m) is not permitted by
    the robust controller, so judged by it, it is withdrawn, never printed."""
    from certexplain.explain.counterfactual import recheck
    a = crawl.counterfactual(CLOSE, "crawl", exact=True)
    assert recheck(crawl, a, "crawl", exact=True).status == "optimal"     # fine at the point
    r = recheck(crawl, a, "crawl")
    assert r.status == "unknown" and r.state is None and r.changes == {}
    assert "withdrawn" in r.reason and "over the boxes" in r.reason
