"""Robust proofs over boxes of readings on nonlinear specs: a distance (a square root of two
squares) compared over the box, at one state and at one tick of a spec with time. Both
solvers must prove the true obligations; a false claim must be refuted with a counterexample
that the robust and the point runtimes confirm, and that this file checks on its own."""
from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import pytest
import z3

import certexplain
from certexplain.backends.z3backend import Z3Translator
from certexplain.verify.prove import discharge, obligations
from certexplain.verify.robust_prove import NEVER_EARLIER, _Box, _lower, search
from certexplain.views import PointView

ROOT = Path(__file__).resolve().parent.parent
NOISY = ROOT / "specs" / "construction_noisy.toml"


def _separation(s: dict) -> float:
    return math.hypot(s["human.x"] - s["robot.x"], s["human.y"] - s["robot.y"])


@pytest.fixture(scope="module")
def noisy():
    return certexplain.load(NOISY)


def test_construction_noisy_robust_obligations_proved_by_both_solvers(noisy):
    robust = [o for o in obligations(noisy) if o.kind == "robust"]
    assert NEVER_EARLIER in {o.id for o in robust} and len(robust) == 1 + len(noisy.spec.properties)
    for ob in robust:
        out = discharge(noisy, ob)                                # the default 10 s
        assert out.status == "proved", (ob.id, out.results)
        assert {r.result for r in out.results.values()} == {"unsat"} and set(out.results) == {"z3", "cvc5"}


def _confirmed_by_hand(env, ce, below: float):
    readings, truth = ce["state"], ce["true_state"]
    for v in ("human.x", "human.y", "env.visibility"):
        assert abs(Fraction(truth[v]) - Fraction(readings[v])) <= Fraction(env.spec.variables[v].uncertainty)
    assert env.decide(readings, request=ce["candidate"]).behaviour == "continue" == ce["decision"]
    assert 1.5 <= _separation(truth) < below                # robust continue keeps 1.5 m
    assert PointView(env).decide(truth, request=ce["candidate"]).behaviour == ce["exact_decision"]


def test_a_false_claim_over_the_separation_is_refuted_and_the_runtimes_confirm_it(tmp_path):
    """Continuing needs a worst case of 1.5 m over the box, not 1.55 m at the true state.
    The solvers' models of the whole box question come slowly (nonlinear); the search of
    robust_prove (a true state from z3, readings around it from the robust runtime) finds
    one within the same time limit."""
    p = tmp_path / "noisy.toml"
    p.write_text(NOISY.read_text() + '''
[[properties]]
id = "continue-keeps-1.55"
claim = "implies(decision == 'continue', separation >= 1.55)"
''')
    env = certexplain.load(p)
    ob = next(o for o in obligations(env) if o.id == "robust.continue-keeps-1.55")
    out = discharge(env, ob, 3000)
    assert out.status == "refuted" and out.confirmed, (out.results, out.note)
    _confirmed_by_hand(env, out.counterexample, 1.55)
    _confirmed_by_hand(env, search(env, ob, 5000), 1.55)
    kept = next(o for o in obligations(env) if o.id == "robust.moving-keeps-clearance")
    assert search(env, kept, 2000) is None               # a true claim: nothing to confirm


def test_never_earlier_at_a_tick_of_a_spec_with_time_and_an_uncertainty():
    """The shipped construction envelope: time, collections and declared uncertainties. At
    one tick from any memory the robust decision is never earlier than the exact one, and a
    property that reads no time holds over boxes (the claim read at every point)."""
    from certexplain.temporal.prove import per_tick, tick_envelope, tick_robust_obligations
    env = certexplain.load(ROOT / "specs" / "construction.toml")
    obs = {o.id: o for o in tick_robust_obligations(env)}
    assert "robust.continue-only-after-settling" not in obs            # it reads time
    for oid in (NEVER_EARLIER, "robust.close-means-stop", "robust.continue-needs-visibility",
                "robust.moving-keeps-clearance"):
        out = per_tick(discharge(tick_envelope(env), obs[oid]))
        assert out.status == "proved", (oid, out.results)


def test_a_per_tick_robust_claim_not_proved_is_unknown_never_refuted(tmp_path):
    """At one tick the memory is free, so a counterexample may need a memory no run reaches:
    a false claim is `unknown` there (with the reason), never `refuted`."""
    from certexplain.temporal.prove import per_tick, tick_envelope, tick_robust_obligations
    text = (ROOT / "specs" / "construction.toml").read_text() + """
[[properties]]
id = "continue-means-far"
claim = "implies(decision == 'continue', separation >= 5.0)"
"""
    p = tmp_path / "c.toml"
    p.write_text(text)
    env = certexplain.load(p)
    ob = next(o for o in tick_robust_obligations(env) if o.id == "robust.continue-means-far")
    out = per_tick(discharge(tick_envelope(env), ob))
    assert out.status == "unknown" and out.counterexample is None
    # the solvers find a state for a memory no run reaches, or (on a loaded machine) give no
    # answer within the default time: unknown either way, with the reason said
    assert "memory no run reaches" in out.note or "no answer in time" in out.note, out.note


def test_ssm_with_uncertain_positions_and_speed_proved(tmp_path):
    """ISO/TS 15066 SSM: the protective distance grows with the speed squared."""
    text = (ROOT / "specs" / "ssm_iso15066.toml").read_text()
    for old, new in (('actionable = true, doc = "human position" }', 'actionable = true, uncertainty = 0.1, '
                      'doc = "human position" }'),
                     ('range = [-10, 10], actionable = true }', 'range = [-10, 10], actionable = true, '
                      'uncertainty = 0.1 }'),
                     ('range = [0, 2], actionable = true,', 'range = [0, 2], actionable = true, uncertainty = 0.02,')):
        assert old in text
        text = text.replace(old, new, 1)
    p = tmp_path / "ssm_noisy.toml"
    p.write_text(text)
    env = certexplain.load(p)
    assert {n for n, v in env.spec.variables.items() if v.uncertainty} == {"human.x", "human.y", "robot.speed"}
    for ob in (o for o in obligations(env) if o.kind == "robust"):
        out = discharge(env, ob)
        assert out.status == "proved", (ob.id, out.results)


def test_the_facts_given_to_the_solvers_are_valid_in_the_reals(noisy):
    """The lowering adds facts about squares and square roots (robust_prove._lower); each
    must hold for every value of its terms, so that adding it changes no answer: z3
    proves each on its own, without the box or the domain."""
    bx = _Box(noisy.spec)
    from certexplain.ir import conj
    body = conj([bx.inside(), bx.robust.permitted(noisy.spec.nominal)])
    plain = set(bx.robust.lower(body).side)
    facts = [f for f in _lower(bx.robust, body).side if f not in plain]
    assert len(facts) >= 8
    tr = Z3Translator(noisy.spec)
    for f in facts:
        s = z3.Solver()
        s.set("timeout", 5000)
        s.add(z3.Not(tr.term(f)))
        assert s.check() == z3.unsat, f
