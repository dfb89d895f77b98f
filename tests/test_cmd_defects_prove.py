"""Issue 21: `prove --verify` replays a refuting run that lists members, and a proof note
over boxes says what the proof over runs found (it said "proved" of a refuted property)."""
from __future__ import annotations

import json

import pytest

import certexplain
from certexplain.cli import main
from certexplain.verify.prove import PROVED, REFUTED, UNKNOWN, prove
from conftest import ENVELOPES

CREW_DWELL = ENVELOPES / "crew_dwell.toml"     # members, held_for, one false property
FALSE = "two-near-workers-never-slow-down"
NOISY = ENVELOPES / "dwell_noisy.toml"         # time, an uncertainty, one false property


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    from certexplain.verify.certificate import write
    env = certexplain.load(CREW_DWELL)
    rep = prove(env)
    d = write(rep, str(CREW_DWELL), tmp_path_factory.mktemp("proofs"))
    return env, rep, d


def _entry(d, oid):
    return next(e for e in json.loads((d / "certificate.json").read_text())["obligations"]
                if e["id"] == oid)


def test_refuting_run_lists_members_and_replays_on_the_controller(written):
    env, rep, d = written
    out = {o.obligation.id: o for o in rep.outcomes}[FALSE]
    assert out.status == REFUTED
    run = _entry(d, FALSE)["counterexample"]["run"]
    assert all(isinstance(tk["state"]["workers"], list) for tk in run)
    # the claim, by hand: two workers closer than P.near = 1 m, and not full speed
    ctl = env.controller()
    for tk in run:
        got = ctl.step({**tk["state"], "t": tk["t"]}, request=tk["request"]).behaviour
        assert got == tk["decision"]
    last = run[-1]
    assert sum(w["dist"] < 1.0 for w in last["state"]["workers"]) >= 2
    assert last["decision"] != "full_speed"


def test_verify_replays_the_run_with_member_lists(written):
    from certexplain.verify.certificate import verify
    _, _, d = written
    checks = {c.id: c for c in verify(d).checks}
    c = checks[FALSE]
    assert c.status == REFUTED, c.message                       # verified as refuted
    assert "does not replay" not in c.message and "no variable" not in c.message
    assert all(x.ok for k, x in checks.items() if k != FALSE)


def test_verify_cli_reports_the_refutation_not_an_unreadable_run(written, capsys):
    _, _, d = written
    main(["prove", "--verify", str(d), "--spec", str(CREW_DWELL)])
    text = capsys.readouterr().out
    assert "no variable" not in text and "does not replay" not in text
    assert f"{FALSE}: refuted" in text


def test_an_edited_member_list_no_longer_replays(written):
    from certexplain.temporal.prove import recheck
    from certexplain.verify.prove import obligations
    env, _, d = written
    entry = _entry(d, FALSE)
    ob = next(o for o in obligations(env, {FALSE: entry["depth"]}) if o.id == FALSE)
    run = entry["counterexample"]["run"]
    assert recheck(env, ob, {"run": run}).status == REFUTED
    far = [{**tk, "state": {**tk["state"], "workers": [{"dist": 5.0}]}} for tk in run]
    o = recheck(env, ob, {"run": far})
    assert o.status != REFUTED and "does not replay" in o.error, o.error
    bad = [{**tk, "state": {**tk["state"], "pickers": []}} for tk in run]
    o = recheck(env, ob, {"run": bad})
    assert o.status != REFUTED and "'pickers'" in o.error


def test_note_over_boxes_says_the_property_is_refuted_over_runs():
    rep = prove(certexplain.load(NOISY))
    out = {o.obligation.id: o for o in rep.outcomes}
    assert out["reduced-means-very-confident"].status == REFUTED
    box = out["robust.reduced-means-very-confident"]
    assert box.status == UNKNOWN
    assert "refuted" in box.note and "is proved" not in box.note
    assert out["moving-means-confident"].status == PROVED


def test_over_runs_words():
    from certexplain.temporal.prove import over_runs_words
    assert over_runs_words(PROVED) == "over runs the property is proved for exact readings"
    assert "refuted" in over_runs_words(REFUTED)
    assert "proved" not in over_runs_words(UNKNOWN).replace("not proved", "")
    assert over_runs_words(None) == "the property is not proved over runs"
