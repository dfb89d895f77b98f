"""`check`: each finding on a small envelope that has exactly that fault; the shipped specs."""
from __future__ import annotations

import json

import pytest

import certexplain
from certexplain.cli import main
from certexplain.envelope import Envelope
from certexplain.loader import load_text
from certexplain.verify.check import check
from conftest import COBOT, CONSTRUCTION, SPECS

HEAD = """
[envelope]
id = "t"
version = "0"
[parameters]
a = { value = 1.0, unit = "m" }
b = { value = 3.0, unit = "m" }
s = { value = 0.5, unit = "m/s", range = [0, 1] }
[state.g]
x = { type = "real", unit = "m", range = [0, 10] }
v = { type = "real", unit = "m/s", range = [0, 2] }
k = { type = "enum", values = ["p", "q"] }
[constraints.near]
holds = "g.x <= P.a"
[constraints.far]
holds = "g.x >= P.b"
[constraints.slow]
holds = "g.v <= P.s"
[constraints.is_p]
holds = "g.k == 'p'"
"""
TAIL = """
[policy]
nominal = "go"
"""


def env_of(body: str, head: str = HEAD) -> Envelope:
    return Envelope(load_text(head + body + TAIL, "t.toml", lenient=True))


def findings(env, name=None):
    out = check(env).findings
    return [f for f in out if name is None or f.check == name]


CLEAN = """
[behaviours]
go   = { requires = ["far", "slow"], fallback = "hold" }
hold = { requires = ["slow"], fallback = "stop" }
stop = { requires = [], terminal = true }
"""


def test_clean_envelope_has_no_findings():
    r = check(env_of(CLEAN))
    assert r.consistent and [f.check for f in r.findings] == ["unused_constraint"] * 2
    assert r.to_json()["consistent"] is True


def test_unreachable_behaviour_names_the_minimal_conflict():
    env = env_of("""
[behaviours]
go   = { requires = ["slow", "near", "is_p", "far"], fallback = "stop" }
stop = { requires = [], terminal = true }
""")
    (f,) = findings(env, "unreachable_behaviour")
    assert f.severity == "error" and f.subject == "go" and f.witness is None
    assert sorted(f.details["core"]) == ["far", "near"] and f.details["minimal"]
    assert "P.a = 1.0 m" in f.message and "P.b = 3.0 m" in f.message
    assert not check(env).consistent


def test_terminal_not_always_permitted_has_a_confirmed_witness():
    env = env_of("""
[behaviours]
go   = { requires = ["far"], fallback = "stop" }
stop = { requires = ["slow"], terminal = true }
""")
    (f,) = findings(env, "terminal_not_always_permitted")
    assert f.severity == "error" and f.subject == "stop"
    assert set(f.witness) == set(env.spec.variables)
    assert not env.permitted("stop", f.witness)


def test_unsatisfiable_and_vacuous_constraints():
    head = HEAD + """
[constraints.never]
holds = "g.x > 10"
[constraints.always]
holds = "g.v >= 0 or g.k == 'q'"
"""
    env = env_of("""
[behaviours]
go   = { requires = ["never", "slow"], fallback = "stay" }
stay = { requires = ["always", "slow"], fallback = "stop" }
stop = { requires = [], terminal = true }
""", head)
    got = {(f.check, f.subject, f.severity) for f in findings(env)}
    assert ("unsatisfiable_constraint", "never", "error") in got
    assert ("vacuous_constraint", "always", "warning") in got
    assert ("unreachable_behaviour", "go", "error") in got
    assert not any(c == "vacuous_constraint" and s != "always" for c, s, _ in got)


def test_redundant_requirement_says_what_implies_it():
    head = HEAD + """
[constraints.nearish]
holds = "g.x <= 2 * P.a"
"""
    env = env_of("""
[behaviours]
go   = { requires = ["near", "nearish", "slow"], fallback = "stop" }
stop = { requires = [], terminal = true }
""", head)
    (f,) = findings(env, "redundant_requirement")
    assert f.severity == "warning" and f.details["constraint"] == "nearish"
    assert f.details["implied_by"] == ["near"]


def test_non_monotone_fallback_witness_is_confirmed():
    env = env_of("""
[behaviours]
go   = { requires = ["near"], fallback = "hold" }
hold = { requires = ["far"], fallback = "stop" }
stop = { requires = [], terminal = true }
""")
    (f,) = findings(env, "non_monotone_fallback")
    assert f.severity == "warning" and f.subject == "go" and f.details["fallback"] == "hold"
    assert env.permitted("go", f.witness) and not env.permitted("hold", f.witness)
    assert check(env).consistent                          # a warning, not an error


def test_structural_faults_from_a_lenient_load():
    env = env_of("""
[behaviours]
go   = { requires = ["far"], fallback = "hold" }
hold = { requires = ["slow"], fallback = "go" }
lost = { requires = ["slow"], fallback = "nowhere" }
stop = { requires = [], terminal = true }
""")
    got = {(f.check, f.subject) for f in findings(env)}
    assert {("fallback_cycle", "go"), ("fallback_cycle", "hold"),
            ("fallback_dangling", "lost")} <= got


def test_parameter_out_of_range_and_assumption_violated():
    head = HEAD.replace('s = { value = 0.5, unit = "m/s", range = [0, 1] }',
                        's = { value = 1.5, unit = "m/s", range = [0, 1] }')
    body = CLEAN + """
[[assumptions]]
id = "near-inside-far"
holds = "P.b <= P.a"
"""
    env = env_of(body, head)
    got = {(f.check, f.subject, f.severity) for f in findings(env)}
    assert ("parameter_out_of_range", "s", "error") in got
    assert ("assumption_violated", "near-inside-far", "error") in got
    (a,) = findings(env, "assumption_violated")
    assert "P.a = 1.0" in a.message and "P.b = 3.0" in a.message


def test_unit_mismatch_is_an_error_naming_the_units():
    head = HEAD + """
[constraints.mixed]
holds = "g.x + g.v * 2 <= P.b"
[constraints.fine]
holds = "g.x / g.v >= 2 * P.a / P.s"
"""
    env = env_of(CLEAN.replace('["far", "slow"]', '["far", "slow", "mixed", "fine"]'), head)
    (f,) = findings(env, "unit_mismatch")
    assert f.subject == "mixed" and f.severity == "error"
    assert "[m/s]" in f.message and "[m]" in f.message


def test_property_violated_with_confirmed_counterexample():
    body = CLEAN + """
[[properties]]
id = "wrong"
claim = "implies(g.v <= P.s, decision == 'go')"
"""
    env = env_of(body)
    (f,) = findings(env, "property_violated")
    d = env.decide(f.witness, request=f.details["candidate"])
    assert d.behaviour == f.details["decision"] != "go"
    assert f.witness["g.v"] <= 0.5


def test_naive_and_incremental_agree(tmp_path):
    env = certexplain.load(SPECS / "paper_table2.toml", lenient=True)
    a = check(env).to_json()["findings"]
    b = check(env, incremental=False).to_json()["findings"]
    strip = lambda fs: [{k: v for k, v in f.items() if k != "witness"} for f in fs]
    assert strip(a) == strip(b)


# the shipped and public envelopes -------------------------------------------------------
def test_paper_table2_cannot_select_manual_follow():
    env = certexplain.load(SPECS / "paper_table2.toml", lenient=True)
    r = check(env)
    assert not r.consistent
    errors = [f for f in r.findings if f.severity == "error"]
    assert [(f.check, f.subject) for f in errors] == [("unreachable_behaviour", "manual_follow")]
    assert sorted(errors[0].details["core"]) == ["guidance_zone", "proximity"]


def test_construction_checks_clean():
    env = certexplain.load(CONSTRUCTION, lenient=True)
    r = env.check()
    assert r.consistent, r.text()
    for f in r.findings:                     # every witness printed is confirmed
        if f.witness:
            assert set(f.witness) - {"t", "memory"} == set(env.spec.variables)
            env.decide(f.witness)            # a tick with its memory (docs/time.md)


def test_cobot_envelope_checks_clean():
    r = check(certexplain.load(COBOT, lenient=True))
    assert r.consistent, r.text()


def test_cli_exit_codes(tmp_path, capsys):
    assert main(["check", str(CONSTRUCTION), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["consistent"] is True and isinstance(out["findings"], list)
    assert main(["check", str(SPECS / "paper_table2.toml"), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["consistent"] is False and out["findings"]
    for f in out["findings"]:
        assert {"check", "severity", "subject", "message", "witness"} <= set(f)
        assert f["severity"] in ("error", "warning", "info")
    assert main(["check", str(SPECS / "paper_table2.toml")]) == 1
    text = capsys.readouterr().out
    assert "unreachable_behaviour" in text and "manual_follow" in text
    bad = tmp_path / "bad.toml"
    bad.write_text("[envelope]\nid = 'x'\n")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "Traceback" not in err


def test_shadowed_behaviour_is_a_note():
    env = env_of("""
[behaviours]
go   = { requires = ["slow"], fallback = "hold" }
hold = { requires = ["slow", "far"], fallback = "stop" }
stop = { requires = [], terminal = true }
""")
    (f,) = findings(env, "shadowed_behaviour")
    assert f.severity == "info" and f.subject == "hold" and f.details["candidates"] == ["go"]
    assert check(env).consistent


def test_a_timeout_is_never_a_clean_bill():
    env = certexplain.load(CONSTRUCTION, lenient=True)
    r = check(env, timeout_ms=1)
    for f in r.findings:
        if f.check == "inconclusive":
            assert f.severity == {"unreachable_behaviour": "error", "unsatisfiable_constraint": "error",
                                  "terminal_not_always_permitted": "error",
                                  "property_violated": "error", "assumption_violated": "error"}.get(
                f.details["about"], f.severity)
    assert r.consistent == (not any(f.check == "inconclusive" and f.severity == "error"
                                    for f in r.findings))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_generated_envelopes_incremental_equals_naive(seed):
    import sys
    sys.path.insert(0, str(SPECS.parent / "benchmarks"))
    from bench_check import generate
    env = Envelope(load_text(generate(20, 20, seed), "gen.toml"))
    a, b = check(env), check(env, incremental=False)
    key = lambda r: [(f.check, f.subject, f.details.get("core")) for f in r.findings]
    assert key(a) == key(b)
    assert any(f.check == "unreachable_behaviour" for f in a.findings)
    import z3
    from z3ref import Fresh

    def sat(cids):
        f = Fresh(env)
        f.add(*[f.holds(c) for c in cids])
        return f.check() == z3.sat

    for f in a.findings:
        if f.check == "unreachable_behaviour":        # the core is unsat, and minimal
            core = f.details["core"]
            assert set(core) <= set(env.spec.behaviours[f.subject].requires)
            assert not sat(core)
            assert all(sat([c for c in core if c != x]) for x in core)
