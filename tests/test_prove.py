"""`prove`: obligations discharged by z3 and cvc5 from the same SMT-LIB text; certificates."""
from __future__ import annotations

import json

import pytest

import certexplain
from certexplain.cli import main
from certexplain.envelope import Envelope
from certexplain.loader import load_text
from certexplain.verify import certificate
from certexplain.verify.check import claim_fails
from certexplain.backends.runtime import compile_expr
from certexplain.verify.prove import (CHAINS, TERMINAL, combine, obligations, prove)
from certexplain.verify.solvers import SolverResult, run_cvc5, run_z3
from conftest import COBOT, ROOT, SPECS

SPEC = """
[envelope]
id = "p"
version = "0"
[parameters]
d = { value = 1.0, unit = "m" }
c = { value = 0.7 }
[state.g]
x = { type = "real", unit = "m", range = [-5, 5] }
y = { type = "real", unit = "m", range = [-5, 5] }
conf = { type = "real", range = [0, 1] }
[define]
r = "sqrt(g.x**2 + g.y**2)"
[constraints.clear]
holds = "r >= P.d"
[constraints.seen]
holds = "g.conf >= P.c"
[behaviours]
go   = { requires = ["clear", "seen"], fallback = "slow" }
slow = { requires = ["clear"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "go"
[[properties]]
id = "close-stops"
claim = "implies(r < P.d, decision == 'stop')"
[[properties]]
id = "unseen-stops"
claim = "implies(g.conf < P.c, decision == 'stop')"
"""


def env_of(text: str) -> Envelope:
    return Envelope(load_text(text, "p.toml", lenient=True))


def status(report):
    return {o.obligation.id: o.status for o in report.outcomes}


def test_proved_and_refuted_with_confirmed_counterexample():
    env = env_of(SPEC)
    r = prove(env)
    st = status(r)
    assert st == {TERMINAL: "proved", CHAINS: "proved", "close-stops": "proved",
                  "unseen-stops": "refuted"}
    o = next(o for o in r.outcomes if o.obligation.id == "unseen-stops")
    assert {k: v.result for k, v in o.results.items()} == {"z3": "sat", "cvc5": "sat"}
    ce = o.counterexample
    assert o.confirmed and set(ce["state"]) == set(env.spec.variables)
    assert env.decide(ce["state"], request=ce["candidate"]).behaviour == ce["decision"] != "stop"
    p = env.spec.properties[1]
    assert claim_fails(env, compile_expr(p.claim, env.spec), ce["state"], ce["candidate"])
    assert not r.ok


def test_same_text_goes_to_both_solvers():
    env = env_of(SPEC)
    for ob in obligations(env):
        assert ob.smt2.rstrip().endswith("(check-sat)") and "(set-logic ALL)" in ob.smt2
        a, b = run_z3(ob.smt2), run_cvc5(ob.smt2)
        assert a.result == b.result != "unknown", ob.id


def test_structural_obligations_are_refuted_on_broken_chains():
    text = SPEC.replace('slow = { requires = ["clear"], fallback = "stop" }',
                        'slow = { requires = ["clear"], fallback = "go" }')
    text = text.replace('stop = { requires = [], terminal = true }',
                        'stop = { requires = ["seen"], terminal = true }')
    env = env_of(text)
    r = prove(env)
    by = {o.obligation.id: o for o in r.outcomes}
    assert by[CHAINS].status == "refuted"
    assert by[CHAINS].counterexample["candidate"] in ("go", "slow")
    assert by[TERMINAL].status == "refuted"
    assert not env.permitted("stop", by[TERMINAL].counterexample["state"])


def test_disagreement_and_timeouts_are_never_proofs():
    env = env_of(SPEC)
    ob = obligations(env)[0]
    res = lambda name, r: SolverResult(name, "x", r, 0.0)
    out = combine(env, ob, {"z3": res("z3", "unsat"), "cvc5": res("cvc5", "sat")}, 1000)
    assert out.status == "unknown" and "disagree" in out.error
    out = combine(env, ob, {"z3": res("z3", "unsat"), "cvc5": res("cvc5", "unknown")}, 1000)
    assert out.status == "unknown" and not out.error
    out = combine(env, ob, {"z3": res("z3", "unsat"), "cvc5": res("cvc5", "unsat")}, 1000)
    assert out.status == "proved"


def test_certificates_round_trip_and_detect_stale_specs(tmp_path):
    spec = tmp_path / "p.toml"
    spec.write_text(SPEC.replace('[[properties]]\nid = "unseen-stops"',
                                 '[[properties]]\nid = "unseen-stops-x"').replace(
        "implies(g.conf < P.c, decision == 'stop')",
        "implies(g.conf < P.c, decision != 'go')"))
    (tmp_path / "pyproject.toml").write_text("")           # marks the project root
    env = certexplain.load(spec)
    r = prove(env)
    assert r.ok
    d = certificate.write(r, str(spec), tmp_path / "proofs")
    index = json.loads((d / "certificate.json").read_text())
    assert index["digest"] == env.digest and index["spec"] == "p.toml"
    assert {"z3", "cvc5"} == set(index["solvers"])
    for e in index["obligations"]:
        assert (d / e["file"]).read_text() == next(
            o.smt2 for o in obligations(env) if o.id == e["id"])
    assert certificate.verify(d).ok
    assert main(["prove", "--verify", str(d)]) == 0
    # tampering with a stored obligation is caught
    f = d / index["obligations"][-1]["file"]
    good = f.read_text()
    f.write_text(good.replace("(check-sat)", "(assert false)\n(check-sat)"))
    assert not certificate.verify(d).ok
    f.write_text(good)
    # changing the spec makes the certificate stale
    spec.write_text(spec.read_text().replace("value = 0.7", "value = 0.75"))
    v = certificate.verify(d)
    assert v.stale and not v.ok
    assert main(["prove", "--verify", str(d)]) == 1


def test_cli_prove_writes_certificates_and_exit_codes(tmp_path, capsys):
    spec = tmp_path / "p.toml"
    spec.write_text(SPEC)
    assert main(["prove", str(spec), "--out", str(tmp_path / "out"), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    obs = {o["id"]: o for o in out["obligations"]}
    assert obs["unseen-stops"]["status"] == "refuted"
    assert obs["unseen-stops"]["counterexample"]["state"]
    assert (tmp_path / "out" / "p" / "certificate.json").exists()
    assert obs["close-stops"]["certificate"].endswith("close-stops.smt2")
    assert main(["prove", "--verify", str(tmp_path)]) == 2     # not a certificate directory
    assert main(["prove"]) == 2
    capsys.readouterr()


def test_cobot_property_is_proved(tmp_path):
    r = prove(certexplain.load(COBOT))
    assert status(r)["untracked-stops"] == "proved" and r.ok


@pytest.mark.parametrize("name", ["construction.toml", "paper_table2.toml", "ssm_iso15066.toml"])
def test_committed_certificates_verify(name):
    env = certexplain.load(SPECS / name, lenient=True)
    d = ROOT / "proofs" / env.id
    v = certificate.verify(d)
    assert v.ok, v.text()
    assert v.spec.endswith(name)


def test_verify_all_committed_certificates_from_the_cli(capsys):
    assert main(["prove", "--verify", str(ROOT / "proofs"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ids = {c["envelope"] for c in out["certificates"]}
    assert {"construction-beam-transport", "paper-table2"} <= ids and out["verified"]
