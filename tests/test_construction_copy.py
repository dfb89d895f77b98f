"""The tests' exact construction envelope (tests/envelopes/construction.toml) is the shipped
one (specs/construction.toml) but for the declared uncertainties: most tests pin exact
margins, solver answers and counterfactuals on the copy; the shipped spec's own tests (the
paper's dialogue, the demo, its certificates, its robust decisions) read the shipped file."""
from __future__ import annotations

import dataclasses

import certexplain

from conftest import CONSTRUCTION, CONSTRUCTION_BASE, SHIPPED_CONSTRUCTION


def test_the_copy_is_the_shipped_envelope_with_exact_readings():
    shipped, exact = certexplain.load(SHIPPED_CONSTRUCTION).spec, certexplain.load(CONSTRUCTION).spec
    declared = {k: v.uncertainty for k, v in shipped.variables.items() if v.uncertainty}
    assert declared == {"human.x": 0.1, "human.y": 0.1, "env.visibility": 0.02}
    assert not any(v.uncertainty for v in exact.variables.values())
    assert {k: dataclasses.replace(v, uncertainty=0.0) for k, v in shipped.variables.items()} == exact.variables
    for part in ("parameters", "defines", "constraints", "behaviours", "properties", "nominal", "id",
                 "version"):
        assert getattr(shipped, part) == getattr(exact, part), part
    members = lambda spec: {c: (x.max, x.absent, x.doc, x.fields, x.define_text)
                            for c, x in spec.collections.items()}
    assert members(shipped) == members(exact)


def test_only_the_uncertainty_tells_them_apart():
    """At the paper's clear scene both continue; with the worker 1.55 m away (inside the
    shipped envelope's 0.1 m of doubt) the shipped one stops and the exact one continues."""
    shipped, exact = certexplain.load(SHIPPED_CONSTRUCTION), certexplain.load(CONSTRUCTION)
    assert shipped.decide(CONSTRUCTION_BASE).behaviour == exact.decide(CONSTRUCTION_BASE).behaviour == "continue"
    near = dict(CONSTRUCTION_BASE, **{"human.x": 1.55})
    assert exact.decide(near).behaviour == "continue"
    d = shipped.decide(near)
    assert d.behaviour == "stop" and d.status["proximity"] == "uncertain"
