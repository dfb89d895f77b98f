"""+inf and -inf margins told apart: "Infinity" / "-Infinity" in every JSON (decide --json,
JSON Lines traces) and themselves in Parquet (format certexplain-trace/2); traces of
format 1 (null for both) still read, replay and explain."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

pytest.importorskip("pyarrow")

import certexplain  # noqa: E402
from certexplain.decision import margin_json, margin_value  # noqa: E402
from certexplain.fleet.replay import replay  # noqa: E402
from certexplain.trace import TraceError, TraceWriter, open_trace  # noqa: E402

from conftest import SPECS  # noqa: E402
from fleetspec import run_cli  # noqa: E402

V1 = Path(__file__).parent / "traces_v1"
BASE = {"robot.speed": 0.4, "robot.x": 10.0, "robot.y": 0.0, "env.visibility": 0.9,
        "env.occluder": "none", "env.occluder_zone": "none", "env.occluder_near": "none",
        "human.x": 14.0, "human.y": -2.0, "human.side": "right", "human.guiding": False,
        "robot.load": 450.0}


def test_the_encoding_round_trips():
    for m, j in ((1.5, 1.5, ), (0, 0), (math.inf, "Infinity"), (-math.inf, "-Infinity")):
        assert margin_json(m) == j and margin_value(j) == m
        assert float(json.loads(json.dumps(margin_json(m)))) == m     # Python's float() reads it
    assert margin_json(math.nan) is None and margin_value(None) is None


def test_decide_json_tells_the_infinities_apart(tmp_path, capsys):
    state = dict(BASE)
    del state["human.x"]                     # proximity: a bad reading, -inf (violated)
    p = tmp_path / "s.json"
    p.write_text(json.dumps(state))
    rc, out, _ = run_cli(capsys, "decide", SPECS / "construction.toml", "--state", p, "--json")
    assert rc == 0
    cons = json.loads(out)["constraints"]
    assert cons["proximity"]["margin"] == "-Infinity" and cons["proximity"]["holds"] is False
    assert cons["crew_proximity"]["margin"] == "Infinity" and cons["crew_proximity"]["holds"] is True
    assert "Infinity" not in out.replace('"Infinity"', "").replace('"-Infinity"', "")   # no bare tokens


def test_why_json_margins_use_the_encoding(tmp_path, capsys):
    state = dict(BASE)
    del state["human.x"]
    p = tmp_path / "s.json"
    p.write_text(json.dumps(state))
    rc, out, _ = run_cli(capsys, "why", SPECS / "construction.toml", "--state", p, "--json")
    assert rc == 0
    text = json.dumps(json.loads(out))
    assert '"-Infinity"' in text and "NaN" not in text
    json.loads(out, parse_constant=lambda c: pytest.fail(f"bare {c} in --json"))


def _record(env, path):
    ctl = env.controller()
    with TraceWriter(path, env) as w:
        for i in range(6):
            s = dict(BASE, t=round(0.1 * i, 9))
            if i in (2, 3):
                del s["human.x"]
            w.append(ctl.step(s), s["t"])
    return path


@pytest.mark.parametrize("suffix", [".jsonl", ".parquet"])
def test_traces_of_format_2_keep_the_sign(tmp_path, suffix):
    env = certexplain.load(SPECS / "construction.toml")
    p = _record(env, tmp_path / f"t{suffix}")
    tr = open_trace(p, env)
    assert tr.header["format"] == "certexplain-trace/2"
    recs = list(tr)
    prox = [r["margins"]["proximity"] for r in recs]
    assert isinstance(prox[1], float) and prox[1] > 0 and prox[2:4] == ["-Infinity", "-Infinity"]
    assert all(r["margins"]["crew_proximity"] == "Infinity" for r in recs)
    assert tr.at(0.25).get("mismatch") is None and tr.notes == []
    if suffix == ".jsonl":
        assert '"proximity":"-Infinity"' in p.read_text()
    else:
        import pyarrow.parquet as pq
        col = pq.read_table(p, columns=["margin/proximity", "margin/crew_proximity"])
        assert col.column(0).to_pylist()[2] == -math.inf and col.column(1).to_pylist()[0] == math.inf


@pytest.mark.parametrize("suffix", [".jsonl", ".parquet"])
def test_traces_of_format_1_still_read(suffix):
    env = certexplain.load(V1 / "construction.toml")
    p = V1 / f"construction-v1{suffix}"
    tr = open_trace(p, env)
    assert tr.header["format"] == "certexplain-trace/1"
    recs = list(tr)
    assert len(recs) == 16
    assert [r["margins"]["proximity"] for r in recs[4:7]] == [None] * 3        # -inf, as format 1 wrote it
    assert recs[0]["margins"]["crew_proximity"] is None                          # +inf, the same null
    for t in (0.0, 0.5, 0.9, 1.5):                      # served records: re-decided, no false "forged"
        rec = tr.at(t)
        assert "mismatch" not in rec, (t, rec.get("mismatch"))
    assert tr.notes == []
    r = replay(env, [str(p)]).to_json()
    assert r["ticks"] == 16 and r["changed"] == 0


def test_a_format_1_trace_is_not_appended_to(tmp_path):
    env = certexplain.load(V1 / "construction.toml")
    for suffix in (".jsonl", ".parquet"):
        p = tmp_path / f"old{suffix}"
        p.write_bytes((V1 / f"construction-v1{suffix}").read_bytes())
        with pytest.raises(TraceError, match="certexplain-trace/1 trace; .*write a new trace"):
            w = TraceWriter(p, env)
            w.close()
        assert p.read_bytes() == (V1 / f"construction-v1{suffix}").read_bytes()


def test_ask_on_a_format_1_trace(capsys):
    rc, out, err = run_cli(capsys, "ask", V1 / "construction.toml", "--trace", V1 / "construction-v1.jsonl",
                           "--at", "0.5", "why did you stop?")
    assert rc == 0, err
    assert "forged" not in out and "Traceback" not in err
