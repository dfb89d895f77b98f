"""certexplain.testing: the strategies respect ranges and fixed values, and boundary_states
really does land next to the boundary, on both sides."""
from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import InvalidArgument

import certexplain.testing as testing
from certexplain.testing import boundary_states, decisions, states
from certexplain.state import reading_problem
from certexplain.views import PointView

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def test_public_surface():
    assert testing.__all__ == ["states", "boundary_states", "decisions"]


def test_states_are_in_domain_and_respect_fixed(construction):
    spec = construction.spec

    @FAST
    @given(states(construction, fixed={"robot.speed": 0.25, "human.side": "left"}))
    def run(s):
        assert set(s) - set(spec.collections) == set(spec.variables)
        assert all(reading_problem(spec.variables[k], v) is None for k, v in s.items()
                   if k in spec.variables)
        assert s["robot.speed"] == 0.25 and s["human.side"] == "left"
        assert construction.decide(s).input_errors == []

    run()


def test_boundary_states_hit_both_sides_within_width(construction):
    seen = []
    width = 0.01

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(boundary_states(construction, "proximity", width=width))
    def run(s):
        m = PointView(construction).margins(s)["proximity"]       # exact, not over the box
        assert -width <= m <= width
        assert construction.decide(s).input_errors == []
        seen.append(m >= 0)

    run()
    assert any(seen) and not all(seen)            # holding and violated states both occur


def test_boundary_states_respect_fixed_values(cobot):
    @FAST
    @given(boundary_states(cobot, width=0.05, fixed={"env.tracking": 0.8}))
    def run(s):
        assert s["env.tracking"] == 0.8
        m = cobot.margins(s)
        assert any(abs(v) <= 0.05 for c, v in m.items())

    run()


def test_boundary_states_find_cases_random_sampling_misses(cobot):
    """A 1e-6 band around gap_halt is essentially never hit by uniform sampling."""
    @FAST
    @given(boundary_states(cobot, "apart", width=1e-6))
    def run(s):
        assert abs(s["human.gap"] - 0.4) <= 1e-6

    run()


def test_decisions_are_the_controllers(construction):
    """Drawn decisions agree with a controller written by hand (tests/hand_construction.py),
    which shares no code with the generated one."""
    from hand_construction import hand_decide

    @FAST
    @given(decisions(construction, requests=[None, "manual_follow"]))
    def run(d):
        assert d.candidate in ("continue", "manual_follow")
        assert hand_decide(d.state, d.request)[0] == d.behaviour

    run()


@pytest.mark.parametrize("call, message", [
    (lambda e: states("spec.toml"), "Expected an Envelope (from certexplain.load) but got envelope='spec.toml'"),
    (lambda e: states(e, fixed=[1]), "but got fixed=[1]"),
    (lambda e: states(e, fixed={"human.z": 1.0}), "Expected fixed to name variables"),
    (lambda e: states(e, fixed={"robot.speed": 9.0}), "but got fixed['robot.speed']=9.0"),
    (lambda e: boundary_states(e, width=0), "Expected width to be a positive finite number but got width=0"),
    (lambda e: boundary_states(e, "nope"), "but got constraint='nope'"),
    (lambda e: decisions(e, requests=["fly"]), "but got requests=['fly']"),
    (lambda e: decisions(e, states=3), "Expected a strategy of states but got states=3"),
])
def test_argument_errors(construction, call, message):
    with pytest.raises(InvalidArgument) as err:
        call(construction)
    assert message in str(err.value)


def test_options_are_keyword_only(construction):
    with pytest.raises(TypeError):
        states(construction, {"robot.speed": 0.2})
    with pytest.raises(TypeError):
        boundary_states(construction, "proximity", 0.1)


def test_a_constraint_without_a_boundary_band_is_refused_when_drawn(construction):
    strategy = boundary_states(construction, "guiding", width=0.5)   # a bool: margins are +-1

    @settings(max_examples=1, deadline=None)
    @given(strategy)
    def run(s):
        pass

    with pytest.raises(InvalidArgument, match="has none in the domain"):
        run()


def test_boundary_states_keep_a_fixed_member_list(construction):
    """`fixed` may pin a collection's members: every boundary state lists exactly them (the
    solver works in member slots), and the other collection stays free."""
    crew = [{"x": 9.0, "y": -4.0}]
    counts = set()

    @settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(boundary_states(construction, "proximity", width=0.01, fixed={"crew": crew}))
    def run(s):
        assert s["crew"] == crew or [{k: m[k] for k in "xy"} for m in s["crew"]] == crew
        assert -0.01 <= PointView(construction).margins(s)["proximity"] <= 0.01
        counts.add(len(s.get("forklifts", [])))

    run()
    assert len(counts) > 1                                  # the forklifts were drawn, not pinned
