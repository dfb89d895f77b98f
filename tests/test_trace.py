"""The decision trace: header digest, flushed records, torn tail, refusal of a foreign trace."""
from __future__ import annotations

import json

import pytest

from certexplain.loader import load_text
from certexplain.trace import TraceError, TraceWriter, open_trace

from conftest import CONSTRUCTION, CONSTRUCTION_BASE as BASE


def write(env, path, n=20):
    with TraceWriter(path, env) as w:
        for i in range(n):
            s = dict(BASE, **{"env.visibility": 0.9 - i * 0.03})
            w.append(env.decide(s), t=i * 0.1)


def test_header_and_records(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    write(construction, p)
    lines = p.read_text().splitlines()
    h = json.loads(lines[0])
    assert h == {"format": "certexplain-trace/2", "envelope": construction.id,
                 "version": construction.version, "digest": construction.digest}
    tr = open_trace(p, construction)
    recs = tr.records()
    assert len(recs) == 20 and tr.warnings == []
    assert recs[0]["behaviour"] == "continue" and recs[-1]["behaviour"] == "pause"
    assert recs[5]["state"]["env.visibility"] == pytest.approx(0.75)
    assert set(recs[0]) >= {"t", "state", "candidate", "request", "behaviour", "active", "binding", "margins"}


def test_each_record_is_flushed(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    w = TraceWriter(p, construction)
    w.append(construction.decide(BASE), t=0.0)
    assert len(p.read_text().splitlines()) == 2         # visible before close
    w.close()


def test_torn_last_line_is_reported_not_fatal(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    write(construction, p, 5)
    with open(p, "a") as f:
        f.write('{"t": 0.5, "state": {"human.x"')          # crash mid-write
    tr = open_trace(p, construction)
    recs = tr.records()
    assert len(recs) == 5
    assert tr.torn is not None and "torn last record" in tr.warnings[0]
    assert tr.last()["t"] == pytest.approx(0.4)
    assert tr.at(99)["t"] == pytest.approx(0.4)


def test_corrupt_middle_line_is_an_error(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    write(construction, p, 3)
    lines = p.read_text().splitlines()
    lines[2] = "garbage"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(TraceError, match=":3: corrupt record"):
        open_trace(p, construction).records()


def test_foreign_digest_refused(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    write(construction, p, 3)
    other = CONSTRUCTION.read_text().replace("value = 1.5", "value = 1.6")
    from certexplain import Envelope
    env2 = Envelope(load_text(other, "other.toml"))
    with pytest.raises(TraceError, match="digest"):
        open_trace(p, env2)
    with pytest.raises(TraceError, match="write a new trace"):
        TraceWriter(p, env2)


def test_not_a_trace(tmp_path):
    p = tmp_path / "x.jsonl"
    p.write_text("hello\n")
    with pytest.raises(TraceError, match="not a certexplain trace"):
        open_trace(p)


def test_at_finds_the_record_in_force(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    write(construction, p, 200)
    tr = open_trace(p, construction)
    recs = tr.records()
    for t in [0.0, 0.05, 0.1, 3.33, 10.0, 19.9, 25.0]:
        expect = [r for r in recs if r["t"] <= t]
        got = tr.at(t)
        assert got == (expect[-1] if expect else None), t
    assert tr.at(-1) is None


def test_digest_ignores_formatting_not_content(construction):
    text = CONSTRUCTION.read_text()
    reformatted = text.replace("# The paper's", "#   comment changed: The paper's")
    assert load_text(reformatted).digest == construction.digest
    assert load_text(text.replace("value = 0.6", "value = 0.61")).digest != construction.digest



def test_unwritable_trace_is_an_error_not_a_crash(construction, tmp_path):
    with pytest.raises(TraceError, match="cannot write the trace"):
        TraceWriter(tmp_path / "no" / "such" / "dir" / "t.jsonl", construction)


def test_numpy_scalar_readings_are_recorded(construction, tmp_path):
    import numpy as np
    p = tmp_path / "t.jsonl"
    s = dict(BASE, **{"env.visibility": np.float64(0.52), "human.x": np.int64(4)})
    with TraceWriter(p, construction) as w:
        w.append(construction.decide(s), t=0.0)
    [rec] = open_trace(p, construction).records()
    assert rec["behaviour"] == "slow" and rec["state"]["human.x"] == 4
