"""Property: with collections, every backend agrees with the runtime evaluator.

The runtime loops over the present members of a member list; numpy reduces padded member
columns with a presence mask; the explanation instance (the members of one state as
variables) and the solvers' instance (max slots, presence `C.count > i`) are unrolled
(ir/passes/collections.py) and compiled like any envelope; z3 decides each constraint on
the exact values of the readings. States have 0..max members, random or placed at a
boundary (a worker d_min away, a forklift exactly 1 m off, the speed at k * separation)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import z3
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import certexplain
from certexplain.members import for_solvers, instance, positional, slot_state
from certexplain.testing import states
from z3ref import Fresh

CREW = Path(__file__).resolve().parent / "envelopes" / "crew.toml"
SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.fixture(scope="module")
def crew():
    return certexplain.load(CREW)


def columns(env, rows: list[dict]) -> dict:
    """States as decide_batch columns: scalars, member counts, (n, max) padded fields
    (padding holds junk that must never be read)."""
    out: dict = {}
    for v in env.spec.variables:
        out[v] = np.array([r[v] for r in rows])
    for cname, coll in env.spec.collections.items():
        out[cname] = np.array([len(r.get(cname, [])) for r in rows])
        for f, var in coll.fields.items():
            junk = {"real": np.nan, "int": -7, "bool": True, "enum": "zzz"}[var.type.kind]
            grid = [[m[f] for m in r.get(cname, [])] + [junk] * (coll.max - len(r.get(cname, [])))
                    for r in rows]
            out[f"{cname}.{f}"] = np.array(grid, dtype=object if var.type.kind == "enum" else None)
            if var.type.kind == "enum":
                out[f"{cname}.{f}"] = out[f"{cname}.{f}"].astype(str)
    return out


def exact_comparison(node) -> bool:
    from certexplain.ir import iter_nodes
    return not any(n.op in ("add", "sub", "mul", "div", "sqrt", "pow", "abs") for n in iter_nodes(node))


def z3_holds(inst, state: dict, cid: str) -> bool:
    f = Fresh(inst, domain=False)
    f.pin(state, sorted(v for v in inst.spec.constraints[cid].variables if v in state))
    f.add(z3.Not(f.holds(cid)))
    return f.check() == z3.unsat


def assert_agree(env, state: dict) -> None:
    d = env.decide(state)
    b = env.decide_batch(columns(env, [state]))
    assert b.behaviour[0] == d.behaviour
    fixed, slots = instance(env, state), for_solvers(env)
    fs, ps = slot_state(env, state), positional(env, state)
    di, ds = fixed.decide(fs), slots.decide(ps)
    assert di.behaviour == ds.behaviour == d.behaviour, (d.behaviour, di.behaviour, ds.behaviour)
    for cid, m in d.margins.items():
        assert bool(b.holds[cid][0]) == (m >= 0), cid
        bm = b.margins[cid][0]
        assert bm == m or math.isclose(bm, m, rel_tol=1e-12, abs_tol=1e-12), (cid, bm, m)
        assert (di.margins[cid] >= 0) == (ds.margins[cid] >= 0) == (m >= 0), cid
        if math.isfinite(m) and abs(m) < 1e300:
            assert di.margins[cid] == m or math.isclose(di.margins[cid], m, rel_tol=1e-12), cid
        if exact_comparison(env.spec.constraints[cid].holds) or abs(m) > 1e-9:
            assert z3_holds(slots, ps, cid) == (m >= 0), (cid, m, state)


@SETTINGS
@given(data=st.data())
def test_random_member_counts(crew, data):
    assert_agree(crew, data.draw(states(crew)))


def _boundary(env):
    P = {p.name: p.value for p in env.spec.parameters.values()}
    tiny = st.sampled_from([0.0, 1e-15, -1e-15, 1e-9, -1e-9, 1e-6, -1e-6])

    @st.composite
    def build(draw):
        s = draw(states(env))
        rx, ry = s["robot.x"], s["robot.y"]
        for w in s["workers"]:
            if draw(st.booleans()):
                a = draw(st.floats(0, 2 * math.pi))
                r = P["d_min"] + draw(tiny)
                w["x"] = min(10.0, max(-10.0, rx + r * math.cos(a)))
                w["y"] = min(10.0, max(-10.0, ry + r * math.sin(a)))
        for f in s.get("forklifts", []):
            if s["workers"] and draw(st.booleans()):
                w = s["workers"][0]
                f["x"] = min(10.0, max(-10.0, w["x"] + 1.0 + draw(tiny)))
                f["y"] = w["y"]
        if s["workers"] and draw(st.booleans()):
            w = s["workers"][-1]
            sep = math.sqrt((w["x"] - rx) ** 2 + (w["y"] - ry) ** 2)
            s["robot.speed"] = min(2.0, max(0.0, P["k"] * sep + draw(tiny)))
        return s
    return build()


@SETTINGS
@given(data=st.data())
def test_near_boundary_members(crew, data):
    assert_agree(crew, data.draw(_boundary(crew)))


def test_empty_collections(crew):
    s = {"robot.x": 0.0, "robot.y": 0.0, "robot.speed": 2.0, "workers": [], "forklifts": []}
    d = crew.decide(s)
    assert d.behaviour == "work" and d.margins["clearance"] == math.inf
    assert d.margins["vested"] >= 0 and d.input_errors == []
    assert_agree(crew, s)
    del s["forklifts"]                          # absent = "empty": no forklifts
    assert crew.decide(s).behaviour == "work"


def test_batch_many_rows(crew):
    """Many rows, each with its own member counts, against the runtime row by row."""
    rng = np.random.default_rng(5)
    rows = []
    for _ in range(300):
        nw, nf = int(rng.integers(0, 4)), int(rng.integers(0, 3))
        rows.append({"robot.x": float(rng.uniform(-3, 3)), "robot.y": float(rng.uniform(-3, 3)),
                     "robot.speed": float(rng.uniform(0, 2)),
                     "workers": [{"x": float(rng.uniform(-5, 5)), "y": float(rng.uniform(-5, 5)),
                                  "zone": str(rng.choice(["aisle", "cell"])), "vest": bool(rng.random() < .5),
                                  "carrying": int(rng.integers(0, 21))} for _ in range(nw)],
                     "forklifts": [{"x": float(rng.uniform(-5, 5)), "y": float(rng.uniform(-5, 5)),
                                    "moving": bool(rng.random() < .5)} for _ in range(nf)]})
    b = crew.decide_batch(columns(crew, rows))
    for i, r in enumerate(rows):
        d = crew.decide(r)
        assert b.behaviour[i] == d.behaviour
        for cid, m in d.margins.items():
            assert b.margins[cid][i] == m or math.isclose(b.margins[cid][i], m, rel_tol=1e-12)


def smtlib_holds(slots, ps: dict, cid: str) -> bool:
    """SMT-LIB text (the backend `prove` and `export` write) read by z3: the constraint over
    the solvers' slots, every reading pinned."""
    from certexplain.backends.smtlib import Script
    from certexplain.ir import cmp, conj, const, neg_bool
    from certexplain.ir.passes import Lowering
    low = Lowering(slots.spec, "exact")
    c = slots.spec.constraints[cid]
    pins = [cmp("eq", low.var(k), const(ps[k], slots.spec.variables[k].type))
            for k in sorted(c.variables) if k in ps]
    sc = Script(slots.spec)
    sc.add(low.lower(conj(pins + [neg_bool(low.holds(cid))])))
    s = z3.Solver()
    s.from_string(sc.text())
    r = s.check()
    assert r != z3.unknown
    return r == z3.unsat


def casadi_margins(env, state: dict) -> dict:
    """Each constraint's margin as the casadi backend (the counterfactual NLP) computes it on
    the state's instance, the real fields as symbols."""
    import casadi as ca
    from certexplain.backends.casadi_backend import CasadiTranslator
    from certexplain.ir import margin
    from certexplain.ir.passes import Lowering
    inst, fs = instance(env, state), slot_state(env, state)
    low = Lowering(inst.spec, "exact")
    reals = {k: ca.SX.sym(k) for k, v in inst.spec.variables.items() if v.type.kind == "real"}
    fixed = {k: fs[k] for k in inst.spec.variables if k not in reals}
    out = {}
    for cid, c in inst.spec.constraints.items():
        e = CasadiTranslator(inst.spec, reals, fixed).walk(low.prepare(margin(c.holds)))
        out[cid] = float(ca.Function("f", list(reals.values()), [e])(*[fs[k] for k in reals]))
    return out


def assert_translators_agree(env, state: dict) -> None:
    d = env.decide(state)
    slots, ps = for_solvers(env), positional(env, state)
    cm = casadi_margins(env, state)
    for cid, m in d.margins.items():
        if math.isfinite(m):
            assert cm[cid] == pytest.approx(m, rel=1e-9, abs=1e-9), (cid, cm[cid], m)
        else:                                   # +-inf (no member): only the verdict is comparable
            assert (cm[cid] >= 0) == (m >= 0), (cid, cm[cid], m)
        if exact_comparison(env.spec.constraints[cid].holds) or abs(m) > 1e-9:
            assert smtlib_holds(slots, ps, cid) == (m >= 0), (cid, m, state)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_smtlib_and_casadi_agree_on_random_and_boundary_members(crew, data):
    s = data.draw(st.one_of(states(crew), _boundary(crew)))
    if crew.decide(s).input_errors:
        return
    assert_translators_agree(crew, s)
