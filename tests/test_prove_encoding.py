"""The SMT-LIB decision function agrees with the runtime controller, in z3 and in cvc5."""
from __future__ import annotations

import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

import certexplain
from certexplain.backends.smtlib import Script
from certexplain.ir import cmp, conj, const
from certexplain.ir.passes import Lowering
from certexplain.testing import boundary_states, states
from certexplain.verify.solvers import run_cvc5, run_z3
from conftest import CONSTRUCTION, SPECS


def decided(env, state: dict, candidate: str, run) -> str:
    """The decision the SMT-LIB text forces for a pinned state and candidate (with members:
    on the state's instance, its members and counts pinned too)."""
    if env.spec.collections and env.spec.layout is None:
        from certexplain.members import instance, slot_state
        env, state = instance(env, state), slot_state(env, state)
    low = Lowering(env.spec, "exact")
    pins = [cmp("eq", low.var(n), const(v, env.spec.variables[n].type)) for n, v in state.items()]
    body = conj([low.domain(), *pins, cmp("eq", low.candidate, low.behaviour(candidate)),
                 cmp("eq", low.decided, low.decision())])
    sc = Script(env.spec)
    sc.add(low.lower(body))
    r = run(sc.text())
    assert r.result == "sat", r.reason
    return sc.decode(r.model, low.behaviour_type, "decision")


@pytest.mark.parametrize("spec", [CONSTRUCTION, SPECS / "paper_table2.toml"])
def test_smtlib_decision_matches_the_controller(spec):
    env = certexplain.load(spec)

    @settings(max_examples=15, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(st.one_of(states(env), boundary_states(env, width=1e-3)),
           st.sampled_from(env.behaviours))
    def run(state, candidate):
        # exact arithmetic and float64 may differ within rounding of sqrt's boundary
        assume(all(abs(m) > 1e-9 for m in env.margins(state).values()))
        want = env.decide(state, request=candidate).behaviour
        assert decided(env, state, candidate, run_z3) == want

    run()


def test_cvc5_reads_the_same_decision_function():
    env = certexplain.load(CONSTRUCTION)
    state = {"human.x": 0.8, "human.y": 0.0, "human.side": "right", "human.guiding": True,
             "robot.x": 0.0, "robot.y": 0.0, "robot.speed": 0.2, "robot.load": 300.0,
             "env.visibility": 0.5, "env.occluder": "forklift", "env.occluder_zone": "zone_c",
             "env.occluder_near": "column"}
    for cand in env.behaviours:
        want = env.decide(state, request=cand).behaviour
        assert decided(env, state, cand, run_cvc5) == decided(env, state, cand, run_z3) == want
