"""A counting constraint over members ("at most 2 people within 5 m") from three people:
the counterfactual moves one person out, at the cost of the closed form. For l1 the
cheapest way out of a disc of radius R from (px, py) is along one axis (the farthest point
of an l1 ball from the centre is a vertex): min(sqrt(R^2 - py^2) - |px|, sqrt(R^2 - px^2) - |py|);
the answer is the least of that over the people inside (two may stay)."""
from __future__ import annotations

import math

import pytest

from certexplain import Envelope
from certexplain.loader import load_text

SPEC = """
[envelope]
id = "count"
version = "1"
[parameters]
near  = { value = 5.0, unit = "m" }
crowd = { value = 2, type = "int" }
[state.robot]
x = { type = "real", unit = "m", range = [-20, 20] }
y = { type = "real", unit = "m", range = [-20, 20] }
[collections.people]
max = 3
[collections.people.vars]
x = { type = "real", unit = "m", range = [-20, 20], actionable = true }
y = { type = "real", unit = "m", range = [-20, 20], actionable = true }
[collections.people.define]
d = "sqrt((self.x - robot.x)**2 + (self.y - robot.y)**2)"
[constraints.few]
holds = "count(p.d <= P.near for p in people) <= P.crowd"
[behaviours]
go = { requires = ["few"], fallback = "stop" }
stop = { terminal = true }
[policy]
nominal = "go"
"""
R = 5.0


def closed_form(people) -> float:
    def out(px, py):
        return min(math.sqrt(R * R - py * py) - abs(px), math.sqrt(R * R - px * px) - abs(py))
    return min(out(px, py) for px, py in people)


@pytest.mark.parametrize("people", [
    [(4.5, 0.0), (0.0, 3.0), (-2.0, 0.0)],
    [(3.0, 3.5), (0.0, -1.0), (-1.0, 1.0)],
    [(1.0, 1.0), (-4.0, -2.5), (0.5, -2.0)],
])
def test_one_person_moves_out_at_the_closed_form_cost(people):
    env = Envelope(load_text(SPEC, "count.toml"))
    state = {"robot.x": 0.0, "robot.y": 0.0,
             "people": [{"id": f"p{i}", "x": x, "y": y} for i, (x, y) in enumerate(people)]}
    assert env.decide(state).behaviour == "stop"
    ans = env.counterfactual(state, "go", timeout=2)
    assert ans.status in ("optimal", "feasible"), ans.to_json()
    assert env.decide(ans.state).behaviour == "go"
    want = closed_form(people)
    moved = {k.split("]")[0] for k in ans.changes}
    assert len(moved) == 1, ans.changes                   # one person leaves
    assert want <= ans.cost <= want + 1e-6 + 1e-4 * want, (ans.cost, want)
    if ans.lower_bound is not None:
        assert ans.lower_bound <= want + 1e-12
