"""Collections, time and uncertainty together (docs/collections.md "With time and
uncertainty"): each pair on a small envelope, against references written here (a loop over
the members, the whole history re-read at every tick, points sampled inside the boxes)."""
from __future__ import annotations

import random
import subprocess
import sys

import pytest

import certexplain
from certexplain import SpecError
from certexplain.verify.prove import prove

from conftest import ENVELOPES

CREW_DWELL = ENVELOPES / "crew_dwell.toml"
CREW_NOISY = ENVELOPES / "crew_noisy.toml"
CHAIN = ["full_speed", "reduced", "stop"]


# collections and time ---------------------------------------------------------------------
def dwell_reference(run: list[dict]) -> list[str]:
    """crew_dwell.toml, every decision recomputed from the whole history."""
    out = []
    for n, s in enumerate(run):
        ws = s.get("workers", [])
        bad = any(not isinstance(w.get("dist"), (int, float)) or not 0 <= w["dist"] <= 20 for w in ws)
        conf = s["env.camera_conf"]
        start = n
        while start > 0 and run[start - 1]["env.camera_conf"] >= 0.6:
            start -= 1
        settled = conf >= 0.6 and s["t"] - run[start]["t"] >= 0.5
        not_close = not bad and all(w["dist"] >= 0.5 for w in ws)
        clear = not bad and all(w["dist"] >= 1.0 for w in ws)
        out.append("full_speed" if settled and clear and not_close else
                   "reduced" if not_close else "stop")
    return out


def crew_run(rng: random.Random, n: int) -> list[dict]:
    t, conf, out = 0.0, 0.7, []
    for _ in range(n):
        conf = min(1.0, max(0.0, conf + rng.choice([-0.15, 0.0, 0.05, 0.1])))
        ws = [{"id": f"w{i}", "dist": rng.choice([0.3, 0.7, 1.0, 2.5, rng.uniform(0, 4)])}
              for i in range(rng.randint(0, 3))]
        if rng.random() < 0.03 and ws:
            ws[0]["dist"] = "far"                       # a bad field: fail-safe
        s = {"env.camera_conf": conf, "t": t}
        if ws or rng.random() < 0.5:
            s["workers"] = ws
        out.append(s)
        t += rng.choice([0.05, 0.1, 0.25])
    return out


def test_the_controller_with_members_agrees_with_the_whole_history_reference():
    env = certexplain.load(CREW_DWELL)
    seen = set()
    for seed in range(5):
        run = crew_run(random.Random(seed), 150)
        ctl = env.controller()
        got = [ctl.step(s).behaviour for s in run]
        assert got == dwell_reference(run)
        seen |= set(got)
    assert seen == set(CHAIN)


def test_a_bad_member_is_named_and_fails_safe_at_a_tick():
    ctl = certexplain.load(CREW_DWELL).controller()
    d = ctl.step({"env.camera_conf": 0.9, "t": 0.0, "workers": [{"id": "w1", "dist": "far"}]})
    assert d.behaviour == "stop"
    assert any("workers" in e.get("variable", "") for e in d.input_errors)


def test_prove_over_runs_with_members_proves_and_refutes_with_a_run_of_members():
    env = certexplain.load(CREW_DWELL)
    report = prove(env)
    status = {o.obligation.id: o for o in report.outcomes}
    assert status["full-speed-only-when-settled-and-clear"].status == "proved"
    bad = status["two-near-workers-never-slow-down"]
    assert bad.status == "refuted"
    run = bad.counterexample["run"]
    ctl = env.controller()
    for tk in run:                        # the run as users write it replays to its decisions
        state = {**tk["state"], "t": tk["t"]}
        assert isinstance(state.get("workers", []), list)
        assert ctl.step(state, tk["request"]).behaviour == tk["decision"]
    last = {**run[-1]["state"]}
    near = sum(1 for w in last.get("workers", []) if w["dist"] < 1.0)
    assert near >= 2 and run[-1]["decision"] != "full_speed"


def test_check_over_runs_with_members_finds_the_false_property_only():
    report = certexplain.load(CREW_DWELL).check()
    errors = [f for f in report.findings if f.severity == "error"]
    assert [(f.check, f.subject) for f in errors] == [("property_violated",
                                                       "two-near-workers-never-slow-down")]


# collections and uncertainty --------------------------------------------------------------
def _noisy_exact(x: float, ws: list[float]) -> str:
    d = [abs(w - x) for w in ws]
    not_close = min(d, default=float("inf")) >= 0.5
    clear = all(v >= 1.0 for v in d) and sum(v < 2.0 for v in d) <= 1
    return "full_speed" if clear and not_close else "reduced" if not_close else "stop"


def test_robust_decisions_over_members_never_earlier_than_any_point_of_the_box():
    env = certexplain.load(CREW_NOISY)
    rng = random.Random(7)
    later = 0
    for _ in range(400):
        x = rng.uniform(-3, 3)
        ws = [rng.choice([x + rng.choice([-1, 1]) * rng.uniform(0.4, 2.2), rng.uniform(-5, 5)])
              for _ in range(rng.randint(0, 3))]
        d = env.decide({"robot.x": x, "workers": [{"x": w} for w in ws]})
        assert d.robust
        for p in (x - 0.05, x + 0.05, rng.uniform(x - 0.05, x + 0.05)):
            e = _noisy_exact(p, ws)
            assert CHAIN.index(d.behaviour) >= CHAIN.index(e), (x, ws, p)
        later += CHAIN.index(d.behaviour) > CHAIN.index(_noisy_exact(x, ws))
        if not ws:
            assert d.behaviour == "full_speed" and d.status["not_close"] == "holds"
    assert later > 0


def test_robust_why_over_members_names_the_member():
    env = certexplain.load(CREW_NOISY)
    s = {"robot.x": 0.0, "workers": [{"id": "w1", "x": 1.02}, {"id": "w2", "x": 5.0}]}
    w = env.why(s)
    assert w.behaviour == "reduced" and w.constraints["clear"].status == "uncertain"
    assert "Proved" in w.text and "workers[w1].x" in w.text
    wn = env.why_not(s, "full_speed")
    assert [f.id for f in wn.violated] == ["clear"]
    cf = env.counterfactual(s, "full_speed", robust=True)
    assert cf.state is not None and env.decide(cf.state).behaviour == "full_speed"


def test_uncertainty_on_a_member_field_is_refused_with_its_place(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(CREW_NOISY.read_text().replace(
        'x = { type = "real", unit = "m", range = [-20, 20], actionable = true }',
        'x = { type = "real", unit = "m", range = [-20, 20], actionable = true, uncertainty = 0.1 }'))
    with pytest.raises(SpecError, match=r"collections\.workers\.vars\]\.x.*uncertainty"):
        certexplain.load(p)
    r = subprocess.run([sys.executable, "-m", "certexplain", "check", str(p)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "bad.toml" in r.stderr


def _draw(rng, var, shape):
    k = var.type.kind
    if k in ("real", "int"):
        lo, hi = var.range
        x = rng.uniform(lo, hi, shape) if k == "real" else rng.integers(int(lo), int(hi) + 1, shape)
        return x.astype(float) if k == "real" else x
    if k == "bool":
        return rng.random(shape) < 0.5
    return rng.choice(list(var.type.values), shape)


def _columns_and_states(env, n, rng, near=None):
    """Random columns (member columns padded to max, counts 0..max, NaN readings now and
    then; `near`: variable -> (lo, hi) to draw in) and the same rows as states."""
    import numpy as np
    spec = env.spec
    cols = {}
    for v, var in spec.variables.items():
        cols[v] = rng.uniform(*near[v], n) if near and v in near else _draw(rng, var, n)
        if var.type.kind == "real":
            cols[v][rng.random(n) < 0.03] = np.nan
    for c, coll in spec.collections.items():
        cols[c] = rng.integers(0, coll.max + 1, n)
        for f, var in coll.fields.items():
            a = rng.uniform(*near[f"{c}.{f}"], (n, coll.max)) if near and f"{c}.{f}" in near \
                else _draw(rng, var, (n, coll.max))
            if var.type.kind == "real":
                a[rng.random((n, coll.max)) < 0.02] = np.nan
            cols[f"{c}.{f}"] = a
    item = lambda x: x.item() if hasattr(x, "item") else x
    states = []
    for i in range(n):
        s = {v: item(cols[v][i]) for v in spec.variables}
        for c, coll in spec.collections.items():
            s[c] = [{f: item(cols[f"{c}.{f}"][i, j]) for f in coll.fields} for j in range(cols[c][i])]
        states.append(s)
    return cols, states


@pytest.mark.parametrize("which", ["crew_noisy", "construction", "members_noisy"])
def test_the_robust_batch_over_members_decides_as_robust_decide(which):
    """Boxed scalar readings and exact member columns: the robust numpy batch gives every
    row robust decide's behaviour, margin lower bounds and upper bounds, bit for bit (bad
    readings, bad member fields, no members and full lists included)."""
    import numpy as np
    from conftest import SPECS
    from conftest import ENVELOPES
    env = certexplain.load({"crew_noisy": CREW_NOISY, "construction": SPECS / "construction.toml",
                            "members_noisy": ENVELOPES / "members_noisy.toml"}[which])
    assert any(v.uncertainty for v in env.spec.variables.values()) and env.spec.collections
    rng = np.random.default_rng(7)
    near = {"crew_noisy": None,
            "construction": {"human.x": (-3, 3), "human.y": (-3, 3), "robot.x": (-1, 1), "robot.y": (-1, 1),
                             "env.visibility": (0.3, 1.0), "crew.x": (-4, 4), "crew.y": (-4, 4),
                             "forklifts.x": (-6, 6), "forklifts.y": (-6, 6)},
            "members_noisy": {"robot.x": (-3, 3), "robot.y": (-3, 3), "workers.x": (-4, 4),
                              "forks.x": (-4, 4)}}[which]
    cols, states = _columns_and_states(env, 1500, rng, near)
    b = env.decide_batch(cols)
    seen = set()
    for i, s in enumerate(states):
        d = env.decide(s)
        assert d.behaviour == b.behaviour[i], (i, s)
        for k, c in enumerate(env.constraint_ids):
            assert d.margins[c] == b.margins[c][i] or (np.isnan(d.margins[c]) and np.isnan(b.margins[c][i])), (i, c)
            assert (d.highs[k] if d.highs else d.margins[c]) == b.margins_hi[c][i], (i, c)
        seen.add(d.behaviour)
        seen |= {st for st in d.status.values()}
    assert "uncertain" in seen and len(seen & set(env.spec.behaviours)) >= 2


def test_an_empty_quantifier_inside_another_is_a_value_not_a_failure():
    """An `all` over no forklifts nested in an `all` over workers is +inf (it holds), in the
    robust evaluator as in the point one: a boxed reading elsewhere must not turn it into a
    fail-safe violation (it did: 'undefined here', and a stop)."""
    from conftest import ENVELOPES
    env = certexplain.load(ENVELOPES / "crew.toml")
    s = {"robot.x": 0.28, "robot.y": 4.0, "robot.speed": 0.5, "forklifts": [],
         "workers": [{"x": -4.3, "y": 3.2, "zone": "aisle", "vest": True, "carrying": 7}]}
    point = env.decide(s)
    boxed = env.decide({**s, "robot.speed": {"value": 0.5, "pm": 0.05}})
    assert point.behaviour == boxed.behaviour == "work"
    assert boxed.margins["forks"] == point.margins["forks"] == float("inf")
    assert boxed.input_errors == []


# the construction envelope's second worker and forklifts ----------------------------------
def _site(**extra):
    from conftest import CONSTRUCTION_BASE
    return {**CONSTRUCTION_BASE, **extra}


def test_the_construction_site_with_a_second_worker_and_forklifts():
    from conftest import SPECS
    env = certexplain.load(SPECS / "construction.toml")
    plain = env.decide(_site())
    assert plain.behaviour == "continue"
    assert env.decide(_site(crew=[], forklifts=[])).margins == plain.margins
    close = env.decide(_site(crew=[{"id": "w2", "x": 1.2, "y": 0.3}]))
    assert close.behaviour == "stop" and close.binding == ("crew_proximity",)
    # the worker at (4, 0); a forklift 1.9 m from them slows the robot only while it moves
    near = {"id": "f1", "x": 4.0, "y": 1.9, "moving": True}
    assert env.decide(_site(forklifts=[near])).behaviour == "slow"
    assert env.decide(_site(forklifts=[{**near, "moving": False}])).behaviour == "continue"
    assert env.decide(_site(forklifts=[{**near, "y": 2.1}])).behaviour == "slow"   # within the
    assert env.decide(_site(forklifts=[{**near, "y": 2.3}])).behaviour == "continue"  # worker's 0.1 m
    bad = env.decide(_site(forklifts=[{**near, "x": "?"}]))
    assert bad.behaviour == "slow" and any(e.get("variable", "").startswith("forklifts")
                                           for e in bad.input_errors)
    ctl = env.controller()
    for k in range(3):
        d = ctl.step(_site(t=0.5 * k, crew=[{"id": "w2", "x": 1.2 + k, "y": 0.0}]))
    assert d.behaviour == "continue"                    # w2 has stepped out of the zone


def test_the_dialogue_moves_the_member_it_is_told_about(tmp_path):
    import json
    from conftest import SPECS
    state = _site(crew=[{"id": "w2", "x": 1.2, "y": 0.3}])
    p = tmp_path / "s.json"
    p.write_text(json.dumps(state))
    r = subprocess.run([sys.executable, "-m", "certexplain", "ask", str(SPECS / "construction.toml"),
                        "--state", str(p), "what if w2 steps back?"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "w2's x" in r.stdout and "full speed" in r.stdout


def test_who_is_too_close_on_the_shipped_site_with_uncertainty():
    """The shipped construction envelope boxes the worker's position: its why is robust, and
    still names the members that violate a constraint over a collection (it said 'Nobody')."""
    from conftest import SPECS
    from certexplain.dialogue import Session, StateTimeline
    env = certexplain.load(SPECS / "construction.toml")
    state = _site(crew=[{"id": "w2", "x": 1.2, "y": 0.3}],
                  forklifts=[{"id": "f1", "x": 4.0, "y": 1.5, "moving": True}])
    w = env.why(state)
    assert w.members == {"crew_proximity": ["w2"], "fork_room": ["f1"]}
    a = Session(env, StateTimeline(env, env.state(state))).ask("who is too close?")
    assert a.text.lower().startswith("w2 and f1") and "1.2 m away" in a.text


def test_the_worker_by_the_forklift_steps_back():
    """ "by the forklift" says where the worker is: the worker moves; the forklift neither
    leaves nor becomes the occluder (it did: 'the forklift steps back' read as it leaving)."""
    from conftest import CONSTRUCTION
    from certexplain.dialogue import Session, StateTimeline
    env = certexplain.load(CONSTRUCTION)
    state = _site(crew=[{"id": "w2", "x": 1.2, "y": 0.3}],
                  forklifts=[{"id": "f1", "x": 4.0, "y": 1.5, "moving": True}])
    s = Session(env, StateTimeline(env, env.state(state)))
    a = s.ask("what if the worker by the forklift steps back?")
    assert a.intent == "what_if" and set(a.content["changes"]) == {"human.x"}
    assert a.content["changes"]["human.x"]["to"] == 5.0
    hidden = dict(state, **{"env.occluder": "forklift", "env.occluder_zone": "zone_c",
                            "env.occluder_near": "column", "env.visibility": 0.5})
    gone = Session(env, StateTimeline(env, env.state(hidden))).ask("what if the forklift leaves?")
    assert gone.content["changes"]["env.occluder"]["to"] == "none"     # the forklift as occluder
