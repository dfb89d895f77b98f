"""The Parquet reader validates as the JSON Lines reader does: NaN, decreasing or string
`t`, a missing column, a null behaviour are clear errors naming the file (exit 2 from every
command, never a traceback); a bit-flipped Parquet file is a clean error naming the file or
reads; a bit-flipped MCAP bag lists the messages it lost under `unreadable`."""
from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")

import certexplain  # noqa: E402
from certexplain.errors import CertexplainError  # noqa: E402
from certexplain.fleet.replay import replay  # noqa: E402
from certexplain.trace import TraceError, TraceWriter, open_trace  # noqa: E402

from conftest import CONSTRUCTION, CONSTRUCTION_BASE  # noqa: E402
from fleetspec import run_cli  # noqa: E402


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    d = tmp_path_factory.mktemp("pq")
    env = certexplain.load(CONSTRUCTION)
    p = d / "good.parquet"
    ctl = env.controller()
    with TraceWriter(p, env, replace=True) as w:
        for i in range(40):
            s = {**CONSTRUCTION_BASE, "env.visibility": 0.5 if 10 <= i < 15 else 0.9, "t": round(0.1 * i, 9)}
            w.append(ctl.step(s), s["t"])
    return env, p


def forged(good, tmp_path, name: str, change) -> Path:
    """The good trace with one column replaced (the header metadata kept)."""
    _, p = good
    table = pq.read_table(p)
    table = change(table)
    out = tmp_path / f"{name}.parquet"
    pq.write_table(table.replace_schema_metadata(pq.read_schema(p).metadata), out)
    return out


def with_t(values, typ=None):
    def change(table):
        i = table.schema.get_field_index("t")
        col = pa.array(values, type=typ) if typ is not None else pa.array(values)
        return table.set_column(i, pa.field("t", col.type), col)
    return change


BAD = {
    "nan t": (with_t([0.0, 0.1, float("nan")] + [0.1 * i for i in range(3, 40)]),
              "row 2: not a decision record: 't' must be a finite number of seconds, got nan"),
    "decreasing t": (with_t([0.1 * i for i in range(20)] + [0.5] + [0.1 * i for i in range(21, 40)]),
                     "row 20: record at t = 0.5 follows one at t = 1.9: records must be in time order"),
    "string t": (with_t([str(0.1 * i) for i in range(40)]),
                 "'t' must be a finite number of seconds, but the column holds string"),
    "inf t": (with_t([0.1 * i for i in range(39)] + [float("inf")]), "row 39: not a decision record: 't' must be"),
    "null t": (with_t([0.1 * i for i in range(39)] + [None], pa.float64()), "row 39: not a decision record"),
    "no behaviour column": (lambda t: t.drop_columns(["behaviour"]), "not a decision trace: no 'behaviour' column"),
    "null behaviour": (lambda t: t.set_column(t.schema.get_field_index("behaviour"), "behaviour",
                                              pa.array(["slow"] * 39 + [None])),
                       "row 39: not a decision record: 'behaviour' must be a behaviour name"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_forged_columns_are_clear_errors(good, tmp_path, capsys, name):
    env, _ = good
    change, message = BAD[name]
    p = forged(good, tmp_path, name.replace(" ", "_"), change)
    with pytest.raises(TraceError) as e:
        tr = open_trace(p, env)
        list(tr)
    assert str(e.value).startswith(str(p)) and message in str(e.value), str(e.value)
    at = "3.95"                  # the last row: a row's fault shows where the row is read
    for args in (("ask", CONSTRUCTION, "--trace", p, "--at", at, "why are you slow?"),
                 ("replay", CONSTRUCTION, p, "--json"),
                 ("decide", CONSTRUCTION, "--trace", p, "--at", at),
                 ("plot", p, "--out", tmp_path / "x.png")):
        rc, out, err = run_cli(capsys, *args)
        said = out + err                          # --json prints the error as JSON on stdout
        assert rc == 2, (args, out, err)
        assert "Traceback" not in said and "Unknown format code" not in said and str(p) in said, (args, said)


def test_the_good_trace_reads(good):
    env, p = good
    recs = list(open_trace(p, env))
    assert len(recs) == 40 and [r["behaviour"] for r in recs][10:15] == ["slow"] * 5
    assert replay(env, [str(p)]).to_json()["changed"] == 0


def test_bit_flipped_parquet_files_are_clean_errors(good, tmp_path, capsys):
    """200 seeded single-bit flips: every one reads or is a TraceError naming the file,
    through open, iteration, at() and replay (never pyarrow's OSError or a traceback)."""
    env, p = good
    raw = p.read_bytes()
    rng = random.Random(24)
    outcomes = {"read": 0, "error": 0}
    for k in range(200):
        b = bytearray(raw)
        pos = rng.randrange(len(b))
        b[pos] ^= 1 << rng.randrange(8)
        q = tmp_path / "flip.parquet"
        q.write_bytes(bytes(b))
        try:
            tr = open_trace(q)
            list(tr)
            tr.at(2.0)
            replay(env, [str(q)])
            outcomes["read"] += 1
        except TraceError as e:
            assert str(q) in str(e), (pos, str(e))
            outcomes["error"] += 1
        except CertexplainError as e:       # e.g. a flipped request naming no behaviour
            assert str(q) in str(e), (pos, str(e))
            outcomes["error"] += 1
    assert outcomes["error"] > 20 and sum(outcomes.values()) == 200, outcomes
    q.write_bytes(raw[: len(raw) // 2])                      # truncated
    rc, _, err = run_cli(capsys, "replay", CONSTRUCTION, q)
    assert rc == 2 and str(q) in err and "Traceback" not in err


def test_a_bit_flipped_mcap_lists_the_lost_message(tmp_path):
    """A flipped record opcode in the MCAP: the reader skips that message; ingest counts
    it under `unreadable` (the bag declares 300 odometry messages; 299 arrive)."""
    pytest.importorskip("rosbags")
    from certexplain.fleet.ingest import ingest
    from certexplain.fleet.mapping import load_mapping
    from fleetbags import store, write
    from test_fleet_ingest import MAPPING, messages
    topics = messages(False)
    bag = write(tmp_path / "bag", "mcap", topics)
    f = next(bag.glob("*.mcap"))
    data = bytearray(f.read_bytes())
    payload = bytes(store().serialize_cdr(topics["/robot/odom"][1][100][1], "nav_msgs/msg/Odometry"))
    at = data.find(payload)
    assert at > 0 and data.count(payload) == 1
    assert data[at - 31] == 0x05                   # the Message record's opcode (MCAP)
    data[at - 31] ^= 0x40
    f.write_bytes(bytes(data))
    env = certexplain.load(CONSTRUCTION)
    (tmp_path / "map.toml").write_text(MAPPING)
    r = ingest(env, bag, load_mapping(tmp_path / "map.toml", env.spec), tmp_path / "t.jsonl")
    assert r.topics["/robot/odom"] == 299 and r.unreadable["/robot/odom"] == 1
    assert json.loads(json.dumps(r.to_json()))["unreadable"] == {"/worker/pose": 1, "/robot/odom": 1}
