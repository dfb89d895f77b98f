"""Proofs and checks over runs of a controller with memory (docs/time.md): k-induction,
counterexample runs replayed by the public controller and judged by a reference written
here, and the temporal defects `check` finds."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

import certexplain
from certexplain.verify.prove import PROVED, REFUTED, prove

from conftest import ENVELOPES

DWELL = (ENVELOPES / "dwell.toml").read_text()


def load(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return certexplain.load(p)


def with_property(pid: str, claim: str) -> str:
    """The envelope with one property; full speed without its rate limit (a rate is a
    division, and a nonlinear base case can outlast the solver budget on a busy machine)."""
    head, _, _ = DWELL.replace('"steady_load", ', "").partition("[[properties]]")
    return head + f'[[properties]]\nid = "{pid}"\nclaim = "{claim}"\n'


def test_the_three_operator_envelope_is_proved(tmp_path):
    rep = prove(load(tmp_path, DWELL))
    assert {o.obligation.id: o.status for o in rep.outcomes} == {
        "builtin.terminal-always-permitted": PROVED, "builtin.chains-end-at-terminal": PROVED,
        "full-speed-only-when-settled": PROVED, "full-speed-only-when-cleared": PROVED,
        "never-stop-to-full-speed": PROVED}
    assert all(o.obligation.depth for o in rep.outcomes if o.obligation.temporal is not None)


def _held_for_in(run, seconds):
    """conf >= 0.6 at every tick of the run's suffix reaching back `seconds` (reference)."""
    last = run[-1]
    ok = lambda tk: isinstance(tk["state"].get("env.camera_conf"), float) and tk["state"]["env.camera_conf"] >= 0.6
    if not ok(last):
        return False
    i = len(run) - 1
    while i > 0 and ok(run[i - 1]):
        i -= 1
    return last["t"] - run[i]["t"] >= seconds


def test_a_false_claim_is_refuted_by_a_run_the_controller_replays(tmp_path):
    env = load(tmp_path, with_property(
        "settled-longer", "implies(decision == 'full_speed', held_for(env.camera_conf >= P.conf_min, 0.75))"))
    out = {o.obligation.id: o for o in prove(env).outcomes}["settled-longer"]
    assert out.status == REFUTED and out.confirmed
    run = out.counterexample["run"]
    assert len(run) >= 3
    lo, hi = env.temporal.dt
    gaps = [b["t"] - a["t"] for a, b in zip(run, run[1:])]
    assert all(lo * (1 - 1e-6) <= g <= hi * (1 + 1e-6) for g in gaps), gaps   # dt, within its jitter
    ctl = env.controller()
    got = [ctl.step({**{k: v for k, v in tk["state"].items() if v is not None}, "t": tk["t"]},
                    tk["request"]).behaviour for tk in run]
    assert got == [tk["decision"] for tk in run]
    assert got[-1] == "full_speed" and _held_for_in(run, 0.5) and not _held_for_in(run, 0.75)


def test_a_claim_true_only_for_slow_ticks_is_refuted_for_fast_ones(tmp_path):
    """Full speed after 0.5 s of confidence means 0.6 s of it only when ticks are at least
    0.35 s apart (two intervals): refuted for dt = [0.05, 0.25], proved (by k-induction
    deeper than 1: the interval before the last counts) for dt = [0.35, 0.4]."""
    text = with_property("settled-0.6", "implies(decision == 'full_speed', held_for(env.camera_conf >= P.conf_min, 0.6))")
    out = {o.obligation.id: o for o in prove(load(tmp_path, text)).outcomes}["settled-0.6"]
    assert out.status == REFUTED
    slow = text.replace("dt = [0.05, 0.25]", "dt = [0.35, 0.4]")
    out = {o.obligation.id: o for o in prove(load(tmp_path, slow, "slow.toml")).outcomes}["settled-0.6"]
    assert out.status == PROVED and out.obligation.depth > 1


def test_prove_cli_writes_certificates_with_k(tmp_path):
    spec = tmp_path / "dwell.toml"
    spec.write_text(DWELL)
    p = subprocess.run([sys.executable, "-m", "certexplain", "prove", str(spec), "--json"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert p.returncode == 0, p.stderr
    cert = json.loads((tmp_path / "proofs" / "cobot-dwell-test" / "certificate.json").read_text())
    assert all(o["status"] == "proved" for o in cert["obligations"])
    assert any(o.get("depth") for o in cert["obligations"])


NEVER = """
[envelope]
id = "never"
version = "1.0.0"
[parameters]
hold = { value = 1.0, unit = "s" }
[state.env]
ok = { type = "bool" }
[time]
dt = [0.1, 0.2]
[constraints.ok]
holds = "env.ok"
[constraints.was_fast]
holds = "held_for(previous_decision == 'fast', P.hold)"
[behaviours]
fast = { requires = ["ok", "was_fast"], fallback = "slow" }
slow = { requires = ["ok"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "fast"
"""

DWELL_WINDOW = """
[envelope]
id = "window"
version = "1.0.0"
[parameters]
settle = { value = 2.0, unit = "s" }
recent = { value = 1.0, unit = "s" }
[state.env]
v = { type = "real", range = [0, 1] }
[time]
dt = [0.1, 0.2]
[constraints.settled]
holds = "held_for(env.v >= 0.5, P.settle)"
[constraints.recently_low]
holds = "within(env.v < 0.5, P.recent)"
[behaviours]
creep = { requires = ["settled", "recently_low"], fallback = "stop" }
stop = { requires = [], terminal = true }
[policy]
nominal = "creep"
"""


def test_check_finds_a_behaviour_that_is_never_resumed(tmp_path):
    rep = load(tmp_path, NEVER).check()
    found = {(f.check, f.subject) for f in rep.findings}
    assert ("never_resumed", "fast") in found or ("unreachable_behaviour", "fast") in found


def test_check_finds_a_dwell_longer_than_its_window(tmp_path):
    rep = load(tmp_path, DWELL_WINDOW).check()
    f = [f for f in rep.findings if f.check == "dwell_exceeds_window"]
    assert f and f[0].subject == "creep" and f[0].details["dwell"] == 2.0 and f[0].details["window"] == 1.0


def test_check_is_quiet_on_a_sound_envelope_with_time(tmp_path):
    rep = load(tmp_path, DWELL).check()
    assert not [f for f in rep.findings if f.check in ("never_resumed", "dwell_exceeds_window",
                                                        "property_violated")]


def test_check_finds_a_property_broken_by_a_run(tmp_path):
    env = load(tmp_path, with_property(
        "settled-longer", "implies(decision == 'full_speed', held_for(env.camera_conf >= P.conf_min, 0.75))"))
    f = [f for f in env.check().findings if f.check == "property_violated"]
    assert f and f[0].subject == "settled-longer" and len(f[0].details["run"]) >= 3


def _refuted_certificate(tmp_path):
    """dwell.toml with full speed no longer waiting for obstacles: its claim that full speed
    comes only when no obstacle was seen for a second is refuted, and written down."""
    from certexplain.verify.certificate import write
    text = DWELL.replace('holds = "not within(env.obstacle, P.clear)"',
                         'holds = "not within(env.camera_conf < 0.3, P.clear)"')
    spec = tmp_path / "uncleared.toml"
    spec.write_text(text)
    rep = prove(certexplain.load(spec))
    out = {o.obligation.id: o for o in rep.outcomes}["full-speed-only-when-cleared"]
    assert out.status == REFUTED
    return spec, write(rep, str(spec), tmp_path / "proofs"), out


def test_verify_rechecks_a_refutation_by_replaying_its_run(tmp_path):
    from certexplain.verify.certificate import verify
    from certexplain.verify.prove import obligations
    spec, d, out = _refuted_certificate(tmp_path)
    checks = {c.id: c for c in verify(d).checks}
    c = checks["full-speed-only-when-cleared"]
    assert c.status == REFUTED and not c.ok, c.message        # verified as refuted, not proved
    assert all(x.ok for k, x in checks.items() if k != "full-speed-only-when-cleared")
    # the evidence is the run: one that no longer breaks the claim is not a refutation
    from certexplain.temporal.prove import recheck
    env = certexplain.load(spec)
    entry = next(e for e in json.loads((d / "certificate.json").read_text())["obligations"]
                 if e["id"] == "full-speed-only-when-cleared")
    ob = next(o for o in obligations(env, {entry["id"]: entry["depth"]}) if o.id == entry["id"])
    run = entry["counterexample"]["run"]
    for bad in (run[-1:], [{**tk, "decision": "reduced"} for tk in run],
                [{**tk, "state": {**tk["state"], "env.obstacle": False}} for tk in run]):
        o = recheck(env, ob, {"run": bad})
        assert o.status != REFUTED and "does not replay" in o.error, o.error
