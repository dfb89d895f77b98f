"""A claim is judged as the runtime evaluates it: `implies`/`and`/`or` short-circuit, so a
guarded division is not a refutation; and `refuted` always carries a confirmed counterexample."""
from __future__ import annotations

from certexplain import Envelope
from certexplain.loader import load_text
from certexplain.verify.prove import prove

SPEC = """
[envelope]
id = "claimdiv"
version = "1"
[state.human]
n = { type = "real", range = [0, 10], actionable = true }
[constraints.c]
holds = "human.n > 0 and 1 / human.n > 0.3"
[behaviours]
go = { requires = ["c"], fallback = "stop" }
stop = { terminal = true }
[policy]
nominal = "go"
[[properties]]
id = "go-means-small"
claim = "implies(decision == 'go', 1 / human.n > 0.3)"
[[properties]]
id = "never-go"
claim = "decision != 'go'"
"""


def test_guarded_division_claim_is_proved_and_a_false_claim_refuted_with_a_witness():
    env = Envelope(load_text(SPEC, "claimdiv.toml"))
    report = prove(env).to_json()
    status = {o["id"]: o for o in report["obligations"]}
    assert status["go-means-small"]["status"] == "proved"
    never = status["never-go"]
    assert never["status"] == "refuted"
    ce = never["counterexample"]
    assert ce is not None
    state = ce.get("state", ce)
    assert env.decide({"human.n": state["human.n"]}).behaviour == "go"


def test_check_agrees(tmp_path):
    env = Envelope(load_text(SPEC.replace('[[properties]]\nid = "never-go"\nclaim = "decision != \'go\'"\n', ""),
                             "claimdiv.toml"))
    report = env.check()
    assert report.consistent, report.text()
