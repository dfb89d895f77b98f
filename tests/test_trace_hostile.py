"""Reading hostile traces: JSON that is not a record is a clear error naming file and line;
a recorded decision is never taken on trust: each record explained is re-decided from its
state, and a record whose decision differs is flagged (issue 15, item 7)."""
from __future__ import annotations

import json
import os

import pytest

from certexplain.trace import TraceError, TraceWriter, open_trace

from conftest import CONSTRUCTION, CONSTRUCTION_BASE as BASE, ROOT
from hostile import cli

SPEC = str(CONSTRUCTION)


def trace(env, path, n=40):
    """Visibility falling from 0.9 to 0.12: continue, then slow, then pause."""
    with TraceWriter(path, env) as w:
        for i in range(n):
            w.append(env.decide(dict(BASE, **{"env.visibility": round(0.9 - i * 0.02, 6)})), t=float(i))
    return path


def edit(path, lineno, fn):
    lines = path.read_text().splitlines()
    lines[lineno - 1] = fn(lines[lineno - 1])
    path.write_text("\n".join(lines) + "\n")


NOT_RECORDS = {
    "empty object": ("{}", "'t' must be a finite number"),
    "a list": ("[1]", "a record is a JSON object, got list"),
    "t a string": ('{"t": "x"}', "'t' must be a finite number"),
    "t NaN": ('{"t": NaN, "state": {}}', "'t' must be a finite number"),
    "t a huge literal": ('{"t": ' + "9" * 5000 + "}", "'t' must be a finite number"),
    "no state": ('{"t": 5.5}', "'state' must be an object"),
    "behaviour a number": ('{"t": 5.5, "state": {}, "behaviour": 3, "candidate": "continue"}', "'behaviour' must be"),
    "margins strings": ('{"t": 5.5, "state": {}, "behaviour": "stop", "candidate": "continue", "request": null, '
                        '"active": [], "binding": [], "margins": {"proximity": "big"}}', "'margins'"),
    "second header": (json.dumps({"format": "certexplain-trace/1", "envelope": "x", "version": "1", "digest": "d"}),
                      "a second header"),
    "nesting bomb": ("[" * 100_000 + "]" * 100_000, "corrupt record"),
    "duplicate key": ('{"t": 5.5, "t": 6.5}', "corrupt record"),
}


@pytest.mark.parametrize("name", NOT_RECORDS, ids=list(NOT_RECORDS))
def test_json_that_is_not_a_record_names_file_and_line(construction, tmp_path, name):
    line, message = NOT_RECORDS[name]
    p = trace(construction, tmp_path / "t.jsonl")
    edit(p, 7, lambda _: line)
    tr = open_trace(p, construction)
    with pytest.raises(TraceError, match=f"t.jsonl:7: .*{message[:20]}"):
        tr.records()
    with pytest.raises(TraceError, match="t.jsonl:7: "):
        for t in (4.0, 5.0, 5.5, 6.0):                        # bisection meets line 7 (t = 5)
            tr.at(t)
    if name not in ("empty object", "a list", "t a string", "second header"):
        return                                            # the four, through the CLI
    for command in (["ask", SPEC, "--trace", p, "--at", "5", "why?"], ["plot", p, "--out", tmp_path / "x.png"],
                    ["chat", SPEC, "--trace", p, "--at", "5"]):
        r = cli(*command, stdin="why?\n")
        assert r.clean_error and "t.jsonl:7:" in r.err, (command, r.err)
    assert not (tmp_path / "x.png").exists()


def test_torn_tail_is_still_skipped_and_reported(construction, tmp_path):
    p = trace(construction, tmp_path / "t.jsonl")
    with open(p, "a") as f:
        f.write('{"t": 40.0, "state": {"env.visib')
    r = cli("ask", SPEC, "--trace", p, "what are you doing?", "--json")
    assert r.rc == 0 and "torn last record ignored" in r.err, r.err
    assert r.json()["t"] == 39.0
    tr = open_trace(p, construction)
    assert tr.latest_with("continue", 100)["t"] == 15.0


def test_records_out_of_time_order_are_an_error(construction, tmp_path):
    p = trace(construction, tmp_path / "t.jsonl", n=5)
    lines = p.read_text().splitlines()
    lines[2], lines[3] = lines[3], lines[2]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(TraceError, match="t.jsonl:4: .*time order"):
        open_trace(p).records()


def forge(p, t, **fields):
    def change(line):
        rec = json.loads(line)
        assert rec["t"] == t
        rec.update(fields)
        return json.dumps(rec)
    edit(p, int(t) + 2, change)


@pytest.mark.parametrize("forged", ["continue", "fly"])
def test_a_forged_decision_is_not_reported_as_the_decision(construction, tmp_path, forged):
    p = trace(construction, tmp_path / "t.jsonl")
    forge(p, 27.0, behaviour=forged, active=[], binding=[])       # visibility 0.36 there: pause
    rec = open_trace(p, construction).at(27.0)
    assert rec["behaviour"] == construction.decide(rec["state"]).behaviour == "pause"
    assert rec["mismatch"]["behaviour"] == forged
    r = cli("ask", SPEC, "--trace", p, "--at", "27", "what are you doing?", "--json")
    assert r.rc == 0, r.err
    a = r.json()
    assert a["behaviour"] == "pause"
    assert any(f"says decision {forged!r}" in n and "'pause'" in n for n in a["trace_notes"])
    r = cli("ask", SPEC, "--trace", p, "--at", "27", "what are you doing?")
    assert "Note: " in r.out and "forged or corrupt" in r.out


def test_a_forged_record_is_not_found_as_an_earlier_decision(construction, tmp_path):
    p = trace(construction, tmp_path / "t.jsonl")
    forge(p, 30.0, behaviour="continue", active=[], binding=[])
    tr = open_trace(p, construction)
    earlier = tr.latest_with("continue", 35.0)
    assert earlier["t"] == 15.0 and "mismatch" not in earlier       # the last true continue
    assert tr.latest_with("pause", 35.0)["t"] == 35.0
    r = cli("ask", SPEC, "--trace", p, "--at", "35", "why did you continue?", "--json")
    assert r.rc == 0 and r.json()["t"] == 15.0, r.out


def test_forged_margins_are_flagged(construction, tmp_path):
    p = trace(construction, tmp_path / "t.jsonl")
    forge(p, 27.0, margins={c: 1.0 for c in construction.spec.constraints})
    rec = open_trace(p, construction).at(27.0)
    assert set(rec["mismatch"]) == {"margins"} and rec["margins"]["visibility"] < 0


def test_chat_prints_the_note(construction, tmp_path):
    p = trace(construction, tmp_path / "t.jsonl")
    forge(p, 27.0, behaviour="continue", active=[], binding=[])
    r = cli("chat", SPEC, "--trace", p, "--at", "27", stdin="why?\n")
    assert r.rc == 0 and "decision at t = 27: pause" in r.out and "(note: " in r.out, r.out


def test_true_records_carry_no_note(construction, tmp_path):
    p = trace(construction, tmp_path / "t.jsonl")
    tr = open_trace(p, construction)
    assert all("mismatch" not in tr.at(float(t)) for t in range(40)) and tr.notes == []
    r = cli("ask", SPEC, "--trace", p, "--at", "27", "why?", "--json")
    assert "trace_notes" not in r.json()


@pytest.mark.parametrize("fields, message", [
    ({"request": "fly"}, "request \"fly\" is not a behaviour"),
    ({"state": {"human.q": 1}}, "names no variable"),
])
def test_records_the_envelope_cannot_decide_are_errors(construction, tmp_path, fields, message):
    p = trace(construction, tmp_path / "t.jsonl")
    forge(p, 27.0, **fields)
    with pytest.raises(TraceError, match="record at t = 27"):
        open_trace(p, construction).at(27.0)
    r = cli("ask", SPEC, "--trace", p, "--at", "27", "why?")
    assert r.clean_error and message in r.err, r.err


def test_bad_readings_in_a_record_fail_safe(construction, tmp_path):
    p = trace(construction, tmp_path / "t.jsonl")
    forge(p, 27.0, state=dict(BASE, **{"env.visibility": 12345}))
    edit(p, 29, lambda line: line.replace('"env.visibility": 12345', '"env.visibility": ' + "9" * 5000))
    rec = open_trace(p, construction).at(27.0)
    assert rec["behaviour"] == "pause" and rec["input_errors"][0]["variable"] == "env.visibility"
    assert "beyond float64" in rec["input_errors"][0]["problem"]


@pytest.mark.parametrize("header", [
    '{"format": "certexplain-trace/1", "digest": 7, "envelope": "x", "version": "1"}',
    '{"format": "certexplain-trace/1"}',
    "[" * 50_000,
])
def test_bad_headers(tmp_path, header):
    p = tmp_path / "t.jsonl"
    p.write_text(header + "\n")
    r = cli("ask", SPEC, "--trace", p, "why?")
    assert r.clean_error and "t.jsonl:1: not a certexplain trace" in r.err, r.err
    r = cli("simulate", SPEC, ROOT / "scenarios" / "forklift_occlusion.toml", "--trace", p)
    assert r.clean_error and "not a certexplain trace" in r.err


def test_trace_naming_a_directory_or_fifo(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, message in [(tmp_path, "is a directory"), (fifo, "not a regular file"),
                          (tmp_path / "none.jsonl", "no such trace file")]:
        for command in (["ask", SPEC, "--trace", path, "why?"], ["plot", path, "--out", tmp_path / "x.png"]):
            r = cli(*command, timeout=30)
            assert r.clean_error and message in r.err, (command, r.err)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_unreadable_trace(construction, tmp_path):
    p = trace(construction, tmp_path / "t.jsonl", n=2)
    p.chmod(0)
    r = cli("ask", SPEC, "--trace", p, "why?")
    assert r.clean_error and "cannot read the trace" in r.err
