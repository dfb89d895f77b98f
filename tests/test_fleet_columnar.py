"""Parquet traces hold the same records as JSON Lines traces (every kind of bad reading
included), carry the header facts in their metadata, and serve every reader of traces."""
from __future__ import annotations

import json
import math

import pytest

pq = pytest.importorskip("pyarrow.parquet")

import certexplain  # noqa: E402
from certexplain.trace import TraceError, TraceWriter, open_trace  # noqa: E402

from conftest import CONSTRUCTION, CONSTRUCTION_BASE, ROOT  # noqa: E402
from fleetspec import cell, run_cli, states  # noqa: E402


def write_both(env, tmp_path, pairs, name="t"):
    for suffix in (".jsonl", ".parquet"):
        with TraceWriter(tmp_path / f"{name}{suffix}", env) as w:
            for i, (s, req) in enumerate(pairs):
                w.append(env.decide(s, request=req), i * 0.1)
    return tmp_path / f"{name}.jsonl", tmp_path / f"{name}.parquet"


def as_json(value):
    """What JSON Lines makes of a reading (non-finite numbers as strings)."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def test_same_records_as_json_lines(tmp_path):
    env = certexplain.load(cell(tmp_path))
    pairs = states(env.spec, 400, seed=3, bad=0.25)
    jl, pa_ = write_both(env, tmp_path, pairs)
    a = open_trace(jl, env).records()
    b = open_trace(pa_, env).records()
    assert len(a) == len(b) == 400
    for x, y, (s, req) in zip(a, b, pairs):
        assert x == dict(y, state={k: as_json(v) for k, v in y["state"].items()})
        again = env.decide(y["state"], request=y["request"])          # as read back from Parquet
        assert again.behaviour == x["behaviour"] and again.request == req
    kinds = {type(v).__name__ for r in b for v in r["state"].values()}
    assert {"str", "bool", "list", "float", "int"} <= kinds        # odd readings kept exactly


def test_header_facts_in_metadata(construction, tmp_path):
    _, p = write_both(construction, tmp_path, [(CONSTRUCTION_BASE, None)] * 3)
    meta = json.loads(pq.read_schema(p).metadata[b"certexplain"])
    assert meta["format"] == "certexplain-trace/2"
    assert (meta["envelope"], meta["version"], meta["digest"]) == (construction.id, construction.version,
                                                                    construction.digest)
    tr = open_trace(p, construction)
    assert tr.header == json.loads((tmp_path / "t.jsonl").read_text().splitlines()[0])
    assert pq.ParquetFile(p).metadata.num_rows == 3


def test_foreign_and_broken_files_refused(construction, tmp_path):
    _, p = write_both(construction, tmp_path, [(CONSTRUCTION_BASE, None)] * 2)
    other = certexplain.load(cell(tmp_path))
    with pytest.raises(TraceError, match="recorded under envelope 'construction-beam-transport'"):
        open_trace(p, other)
    with pytest.raises(TraceError, match="not .*; write a new trace"):
        TraceWriter(p, other)
    import pyarrow as pa
    pq.write_table(pa.table({"x": [1, 2]}), tmp_path / "plain.parquet")
    with pytest.raises(TraceError, match="a Parquet file but not a certexplain trace"):
        open_trace(tmp_path / "plain.parquet")
    (tmp_path / "junk.parquet").write_bytes(b"PAR1 nonsense")
    with pytest.raises(TraceError, match="not a readable Parquet file"):
        open_trace(tmp_path / "junk.parquet")
    with pytest.raises(TraceError, match="no such trace"):
        open_trace(tmp_path / "none.parquet")


def test_append_keeps_the_earlier_rows(construction, tmp_path):
    p = tmp_path / "t.parquet"
    for k in range(3):
        with TraceWriter(p, construction) as w:
            for i in range(5):
                w.append(construction.decide(dict(CONSTRUCTION_BASE, **{"human.x": 1.0 + k + i})), k + i / 10)
    recs = open_trace(p, construction).records()
    assert [r["t"] for r in recs] == [k + i / 10 for k in range(3) for i in range(5)]


def test_unclosed_writer_leaves_no_half_file(construction, tmp_path):
    p = tmp_path / "t.parquet"
    w = TraceWriter(p, construction)
    w.append(construction.decide(CONSTRUCTION_BASE), 0.0)
    assert not p.exists()                                # nothing until the writer closes
    w.close()
    assert len(open_trace(p).records()) == 1 and not list(tmp_path.glob(".*tmp"))


def test_row_groups_and_lookup_by_time(construction, tmp_path):
    from certexplain.fleet.columnar import ParquetTraceWriter
    p = tmp_path / "t.parquet"
    jl = tmp_path / "t.jsonl"
    with ParquetTraceWriter(p, construction, row_group=64) as w, TraceWriter(jl, construction) as wj:
        for i in range(300):
            d = construction.decide(dict(CONSTRUCTION_BASE, **{"env.visibility": (i % 50) / 50}))
            w.append(d, i * 0.1)
            wj.append(d, i * 0.1)
    assert pq.ParquetFile(p).num_row_groups == 5
    a, b = open_trace(jl, construction), open_trace(p, construction)
    for t in (-1.0, 0.0, 0.05, 6.4, 6.45, 17.77, 29.9, 100.0):
        assert a.at(t) == b.at(t)
    assert a.last() == b.last()
    from certexplain.dialogue.timeline import TraceTimeline
    ta, tb = TraceTimeline(jl, construction), TraceTimeline(p, construction)
    for beh in ("continue", "slow", "pause", "stop"):
        for t in (3.0, 12.34, 29.9):
            assert ta.latest_with(beh, t) == tb.latest_with(beh, t), (beh, t)




def test_every_command_reads_and_writes_parquet(tmp_path, capsys):
    """simulate writes it; ask and plot read it, with the same answers as from JSON Lines."""
    scenario = ROOT / "scenarios" / "forklift_occlusion.toml"
    for out in ("t.jsonl", "t.parquet"):
        rc, _, err = run_cli(capsys, "simulate", CONSTRUCTION, scenario, "--trace", tmp_path / out, "--json")
        assert rc == 0, err
    answers = []
    for out in ("t.jsonl", "t.parquet"):
        rc, o, err = run_cli(capsys, "ask", CONSTRUCTION, "--trace", tmp_path / out, "--at", "15", "why did you slow down?", "--json")
        assert rc == 0, err
        answers.append(json.loads(o))
    assert answers[0] == answers[1] and answers[0]["intent"] == "why"
    rc, o, err = run_cli(capsys, "plot", tmp_path / "t.parquet", "--out", tmp_path / "p.png", "--json")
    assert rc == 0 and (tmp_path / "p.png").stat().st_size > 0, err
