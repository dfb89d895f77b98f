"""Uncertainty: robust decisions over boxes of readings, checked against things the
robust code did not compute: the point controller sampled across the box, the solver's
exact extreme, and a hand-written noisy controller."""
from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pytest

import certexplain
from certexplain.explain.uncertainty import extreme
from certexplain.ir.rewrite import margin
from certexplain.verify.check import check
from certexplain.verify.prove import discharge, obligations
from certexplain.verify.robust_prove import NEVER_EARLIER
from certexplain.views import PointView

ROOT = Path(__file__).resolve().parent.parent
CONSTRUCTION = ROOT / "specs" / "construction_noisy.toml"

NOISY = """
[envelope]
id = "noisy"
version = "1.0.0"

[parameters]
near = { value = 1.2, unit = "m" }

[state.human]
dist = { type = "real", unit = "m", range = [0, RANGE], actionable = true, uncertainty = U }

[state.env]
camera_conf = { type = "real", range = [0, 1] }

[constraints.far]
holds = "human.dist >= P.near"

[constraints.seen]
holds = "env.camera_conf >= 0.5"

[behaviours]
full_speed      = { requires = ["far", "seen"], fallback = "reduced" }
reduced         = { requires = ["seen"], fallback = "protective_stop" }
protective_stop = { requires = [], terminal = true }

[policy]
nominal = "full_speed"
"""


def noisy(tmp_path, u="0.1", rng="10", extra=""):
    p = tmp_path / "noisy.toml"
    p.write_text(NOISY.replace("RANGE", rng).replace("= U", "= " + u) + extra)
    return certexplain.load(p)


@pytest.fixture(scope="module")
def construction():
    return certexplain.load(CONSTRUCTION)


def _random_state(r: random.Random) -> dict:
    return {"human.x": r.uniform(-4, 4), "human.y": r.uniform(-4, 4), "robot.x": r.uniform(-1, 1),
            "robot.y": r.uniform(-1, 1), "human.side": r.choice(["left", "right", "front", "back"]),
            "human.guiding": r.random() < 0.5, "robot.speed": r.uniform(0, 0.6),
            "env.visibility": r.uniform(0.2, 0.8), "load": 100.0, "robot.load": 100.0,
            "robot.heading": 0.0, "env.occluder": "none", "env.occluder_zone": "none",
            "env.occluder_near": "none"}


def _full(env, s):
    return {k: v for k, v in s.items() if k in env.spec.variables} | \
        {k: (v.range[0] if v.range else v.type.values[0] if v.type.kind == "enum" else False)
         for k, v in env.spec.variables.items() if k not in s}


def _corners(env, s, rng):
    """Points of the box around s: corners, centre and random points."""
    U = {n: v.uncertainty for n, v in env.spec.variables.items() if v.uncertainty}
    out = [dict(s)]
    for _ in range(24):
        p = dict(s)
        for n, w in U.items():
            lo, hi = env.spec.variables[n].range
            p[n] = min(max(s[n] + rng.choice([-w, w, rng.uniform(-w, w)]), lo), hi)
        out.append(p)
    return out


def test_zero_width_readings_decide_exactly_as_points(construction):
    r = random.Random(1)
    point = PointView(construction)
    for _ in range(100):
        s = _full(construction, _random_state(r))
        zero = {k: ({"value": v, "pm": 0} if construction.spec.variables[k].uncertainty else v)
                for k, v in s.items()}
        d, p = construction.decide(zero), point.decide(s)
        assert d.behaviour == p.behaviour and d.values == p.values


def test_margins_bound_every_point_of_the_box_and_the_solver_extreme(construction):
    """margin <= the exact minimum over the box <= every sampled point's margin, and the
    best-case bound above the exact maximum (proximity: a square root of two squares)."""
    r = random.Random(2)
    point = PointView(construction)
    node = construction.lowering("exact").prepare(margin(construction.spec.constraints["proximity"].holds))
    checked = 0
    for _ in range(12):
        s = _full(construction, _random_state(r))
        b = construction.robust().bounds(s)
        for cid, (lo, hi) in b.items():
            for p in _corners(construction, s, r):
                m = point.margins(p)[cid]
                assert lo <= m <= hi, (cid, s, p)
        ex_lo = extreme(construction, s, node)
        ex_hi = extreme(construction, s, node, maximize=True)
        lo, hi = b["proximity"]
        assert ex_lo.converged and ex_hi.converged
        assert lo <= float(ex_lo.reached) and float(ex_hi.reached) <= hi
        assert float(ex_lo.reached) - lo < 1e-6 and hi - float(ex_hi.reached) < 0.25   # tight below
        checked += 1
    assert checked == 12


def test_robust_decision_never_earlier_than_any_exact_decision_in_the_box(construction):
    r = random.Random(3)
    point = PointView(construction)
    earlier_somewhere = 0
    for _ in range(150):
        s = _full(construction, _random_state(r))
        for req in (None, "manual_follow"):
            d = construction.decide(s, request=req)
            chain = construction.spec.chain(d.candidate)
            for p in _corners(construction, s, r):
                e = point.decide(p, request=req).behaviour
                assert chain.index(d.behaviour) >= chain.index(e), (s, p, req)
                earlier_somewhere += chain.index(e) < chain.index(d.behaviour)
    assert earlier_somewhere > 0          # uncertainty made it more cautious somewhere


def test_batch_agrees_with_decide_row_by_row(construction):
    r = random.Random(4)
    rows = [_full(construction, _random_state(r)) for _ in range(300)]
    cols = {k: np.array([row[k] for row in rows]) for k in rows[0]}
    b = construction.decide_batch(cols)
    for i, row in enumerate(rows):
        d = construction.decide(row)
        assert b.behaviour[i] == d.behaviour
        for c in construction.constraint_ids:
            assert b.margins[c][i] == d.margins[c] and b.margins_hi[c][i] == d.highs[d.ids.index(c)]
            assert b.status[c][i] == d.status[c]


def test_hand_written_noisy_controller(tmp_path):
    env = noisy(tmp_path)
    for dist in np.linspace(1.0, 1.5, 101):
        d = env.decide({"human.dist": float(dist), "env.camera_conf": 0.9})
        exact_far = dist - 0.1 >= 1.2          # the whole box [dist - 0.1, dist + 0.1]
        if abs(dist - 1.3) > 1e-9 and abs(dist - 1.1) > 1e-9:
            assert d.behaviour == ("full_speed" if exact_far else "reduced"), dist
            want = "holds" if exact_far else "violated" if dist + 0.1 < 1.2 else "uncertain"
            assert d.status["far"] == want, dist


def test_prove_never_earlier_proved_and_a_robust_property_refuted(tmp_path):
    env = noisy(tmp_path, extra='''
[[properties]]
id = "full-speed-keeps-1.25"
claim = "implies(decision == 'full_speed', human.dist >= 1.25)"
''')
    obs = {o.id: o for o in obligations(env)}
    assert discharge(env, obs[NEVER_EARLIER]).status == "proved"
    out = discharge(env, obs["robust.full-speed-keeps-1.25"])
    assert out.status == "refuted"
    ce = out.counterexample
    assert ce["decision"] == "full_speed" and ce["true_state"]["human.dist"] < 1.25
    assert abs(ce["true_state"]["human.dist"] - ce["state"]["human.dist"]) <= 0.1


def test_robust_property_proved_where_the_box_makes_it_true(tmp_path):
    env = noisy(tmp_path, extra='''
[[properties]]
id = "full-speed-keeps-near"
claim = "implies(decision == 'full_speed', human.dist >= P.near)"
''')
    obs = {o.id: o for o in obligations(env)}
    assert discharge(env, obs["robust.full-speed-keeps-near"]).status == "proved"


def test_check_warns_when_an_uncertainty_is_too_wide(tmp_path):
    wide = check(noisy(tmp_path, u="6", rng="5"))
    f = [x for x in wide.findings if x.check == "uncertainty_too_wide"]
    assert [x.subject for x in f] == ["full_speed"] and f[0].severity == "warning"
    assert f[0].witness["human.dist"] >= 1.2                 # exactly, it is permitted there
    fine = check(noisy(tmp_path, u="0.1", rng="5"))
    assert not [x for x in fine.findings if x.check == "uncertainty_too_wide"]


def _hostile(env):
    from hypothesis import strategies as st
    from fuzzkit.envelopes import HOSTILE_NUMBERS
    names = list(env.spec.variables)
    valid = {}
    for n, var in env.spec.variables.items():
        k = var.type.kind
        if k in ("real", "int"):
            lo, hi = var.range
            valid[n] = st.floats(lo, hi, allow_nan=False) | st.builds(
                lambda v, w: {"value": v, "pm": w}, st.floats(lo, hi, allow_nan=False),
                st.sampled_from([0, 0.05, 0.1, -1, float("nan"), 10 ** 400, "x"]))
        elif k == "bool":
            valid[n] = st.booleans()
        else:
            valid[n] = st.sampled_from(var.type.values)
    reading = {n: valid[n] | st.sampled_from(HOSTILE_NUMBERS) for n in names}
    return st.fixed_dictionaries({}, optional=reading)


def test_hostile_readings_fail_safe_and_engines_answer_or_refuse(construction):
    from hypothesis import HealthCheck, given, settings, strategies as st
    from certexplain.errors import CertexplainError
    env = construction

    @settings(deadline=None, derandomize=True, database=None, max_examples=25,
              suppress_health_check=list(HealthCheck))
    @given(st.data())
    def run(data):
        s = data.draw(_hostile(env))
        d = env.decide(s)
        centred = {k: (v.get("value") if isinstance(v, dict) else v) for k, v in s.items()}
        chain = env.spec.chain(d.candidate)
        assert chain.index(d.behaviour) >= chain.index(PointView(env).decide(centred).behaviour)
        json.dumps(d.to_json())
        for ask in (lambda: env.decide(s), lambda: env.why(s), lambda: env.why_not(s, "continue"),
                    lambda: env.counterfactual(s, "continue", metric="l1", timeout=2)):
            try:
                ask()
            except CertexplainError:
                pass
    run()
