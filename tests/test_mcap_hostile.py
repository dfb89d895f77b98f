"""Damaged MCAP traces (truncated, bit flips, forged records) are clean errors naming the
file, never a traceback and never other records; a ROS 2 bag is not a trace and a
certexplain trace is not a bag; the writer is atomic and holds the trace's lock."""
from __future__ import annotations

import json
import random

import pytest

pytest.importorskip("mcap")

from certexplain.envelope import load  # noqa: E402
from certexplain.fleet.mcap_trace import TICK, mcap_profile  # noqa: E402
from certexplain.trace import TraceError, TraceWriter, open_trace  # noqa: E402

from conftest import ROOT  # noqa: E402
from fleetspec import run_cli  # noqa: E402

SPEC = ROOT / "specs" / "palletizing.toml"
SCENARIO = ROOT / "scenarios" / "palletizing_shift.toml"


@pytest.fixture(scope="module")
def trace(tmp_path_factory):
    import contextlib
    import io
    from certexplain.cli import main
    d = tmp_path_factory.mktemp("hostile")
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["simulate", str(SPEC), str(SCENARIO), "--trace", str(d / "t.mcap")]) == 0
    return d / "t.mcap"


def outcome(path):
    """The records read from `path`, or the TraceError's message (anything else fails)."""
    try:
        return open_trace(path, load(SPEC)).records()
    except TraceError as e:
        return str(e)


def test_every_truncation_is_a_clean_error(trace, tmp_path):
    data = trace.read_bytes()
    bad = tmp_path / "cut.mcap"
    for n in sorted({0, 1, 7, 8, 20, 40, len(data) // 2, len(data) - 1, len(data) - 30}
                    | set(range(0, len(data), max(1, len(data) // 60)))):
        bad.write_bytes(data[:n])
        got = outcome(bad)
        assert isinstance(got, str) and str(bad) in got, n


def test_bit_flips_are_clean_errors_or_change_nothing(trace, tmp_path):
    data = trace.read_bytes()
    want = outcome(trace)
    assert isinstance(want, list)
    bad = tmp_path / "flip.mcap"
    rng = random.Random(25)
    errors = 0
    for _ in range(250):
        i, bit = rng.randrange(len(data)), rng.randrange(8)
        flipped = bytearray(data)
        flipped[i] ^= 1 << bit
        bad.write_bytes(bytes(flipped))
        got = outcome(bad)
        if isinstance(got, str):
            assert str(bad) in got
            errors += 1
        else:
            assert got == want, i
    assert errors > 200                     # chunk CRCs and the header catch nearly every flip


def test_the_cli_says_which_file_is_damaged(trace, tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(trace.read_bytes()[:-100])
    for args in (["why", SPEC, "--trace", bad], ["ask", SPEC, "--trace", bad, "why?"],
                 ["replay", SPEC, bad], ["decide", SPEC, "--trace", bad]):
        rc, out, err = run_cli(capsys, *args)
        assert rc == 2 and str(bad) in err and "Traceback" not in err, args


def _rewrite(src, dst, edit, follow=False):
    """A copy of an MCAP trace with each tick's JSON passed through `edit` (a well-formed
    file: CRCs right, the damage is in what the records say); `follow`: log times follow
    the edited records' t."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    with open(src, "rb") as f, open(dst, "wb") as out:
        r = make_reader(f)
        w = Writer(out)
        w.start(profile=r.get_header().profile)
        for m in r.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        ids, k = {}, 0
        for s, c, m in r.iter_messages(log_time_order=False):
            if c.id not in ids:
                sid = w.register_schema(s.name, s.encoding, s.data)
                ids[c.id] = w.register_channel(c.topic, c.message_encoding, sid, c.metadata)
            data, ns = m.data, m.log_time
            if c.topic == TICK:
                data = edit(k, data)
                k += 1
                if follow and data != m.data:
                    ns = round(json.loads(data)["t"] * 1e9)
            w.add_message(ids[c.id], ns, data, m.publish_time, m.sequence)
        w.finish()


@pytest.mark.parametrize("edit, follow, message", [
    (lambda k, d: d[:-3] if k == 40 else d, False, "message 40: corrupt record (not JSON)"),
    (lambda k, d: json.dumps({**json.loads(d), "t": "soon"}).encode() if k == 40 else d, False,
     "'t' must be a finite number"),
    (lambda k, d: json.dumps({**json.loads(d), "margins": [1]}).encode() if k == 40 else d, False,
     "'margins' must map"),
    (lambda k, d: json.dumps({**json.loads(d), "t": 0.0}).encode() if k == 200 else d, False,
     "message 200: log time 20000000000 ns is not its record's t = 0 s"),
    (lambda k, d: json.dumps({**json.loads(d), "t": 0.0}).encode() if k == 200 else d, True,
     "records must be in time order"),
])
def test_forged_records_are_named(trace, tmp_path, edit, follow, message):
    bad = tmp_path / "forged.mcap"
    _rewrite(trace, bad, edit, follow)
    got = outcome(bad)
    assert isinstance(got, str) and str(bad) in got and message in got and TICK in got


def test_a_rewritten_copy_is_read_as_the_original(trace, tmp_path):
    copy = tmp_path / "copy.mcap"
    _rewrite(trace, copy, lambda k, d: d)
    assert outcome(copy) == outcome(trace)


def test_a_forged_decision_is_noted_and_re_decided(trace, tmp_path):
    copy = tmp_path / "forged.mcap"

    def lie(k, d):
        rec = json.loads(d)
        return json.dumps({**rec, "behaviour": "teach"}).encode() if rec["behaviour"] == "safe_stop" else d
    _rewrite(trace, copy, lie)
    tr = open_trace(copy, load(SPEC))
    stop = next(r["t"] for r in open_trace(trace).records() if r["behaviour"] == "safe_stop")
    assert tr.at(stop)["behaviour"] == "safe_stop" and tr.at(stop)["mismatch"]["behaviour"] == "teach"
    assert tr.notes and "forged or corrupt" in tr.notes[0]


def test_another_envelope_is_refused(trace):
    with pytest.raises(TraceError, match="digest"):
        open_trace(trace, load(ROOT / "specs" / "construction.toml"))


def _ros_bag(tmp_path):
    pytest.importorskip("rosbags")
    from fleetbags import scalar, store, write
    ts = store(False)
    msgs = [(i * 10**8, scalar(ts, "std_msgs/msg/Float64", 1.0)) for i in range(5)]
    d = write(tmp_path / "bag", "mcap", {"/x": ("std_msgs/msg/Float64", msgs)})
    [mc] = list(d.glob("*.mcap"))
    return d, mc


def test_a_ros_bag_is_not_a_trace_and_a_trace_is_not_a_bag(trace, tmp_path, capsys):
    bag, mc = _ros_bag(tmp_path)
    assert mcap_profile(mc) == "ros2" and mcap_profile(trace) == "certexplain"
    with pytest.raises(TraceError, match="ROS 2 bag"):
        open_trace(mc)
    rc, out, err = run_cli(capsys, "why", SPEC, "--trace", mc)
    assert rc == 2 and "ROS 2 bag" in err and str(mc) in err
    (tmp_path / "map.toml").write_text('[ingest]\nrate = 10.0\nmax_age = 0.5\n[ingest.map]\n'
                                       '"robot.speed" = { topic = "/x", field = "data" }\n')
    rc, out, err = run_cli(capsys, "ingest", SPEC, trace, "--map", tmp_path / "map.toml",
                           "--trace", tmp_path / "out.mcap")
    assert rc == 2 and "a certexplain MCAP trace, not a ROS bag" in err and not (tmp_path / "out.mcap").exists()
    # writing a trace over the bag's file is refused: it is not a trace
    with pytest.raises(TraceError):
        TraceWriter(mc, load(SPEC), replace=True)
    assert mcap_profile(mc) == "ros2"


def test_the_writer_is_atomic_and_locked(trace, tmp_path):
    env = load(SPEC)
    p = tmp_path / "w.mcap"
    p.write_bytes(trace.read_bytes())
    before = p.read_bytes()
    d = env.decide(open_trace(trace).records()[0]["state"])
    with pytest.raises(RuntimeError):
        with TraceWriter(p, env, replace=True) as w:
            w.append(d, 0.0)
            with pytest.raises(TraceError, match="lock|writ"):
                TraceWriter(p, env, replace=True)
            raise RuntimeError("stop mid-run")
    assert p.read_bytes() == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["w.mcap"]
    with TraceWriter(p, env, replace=True) as w:
        w.append(d, 0.0)
        assert p.read_bytes() == before          # not visible before close
    assert len(open_trace(p, env).records()) == 1
    with pytest.raises(TraceError, match="not a finite number >= 0"):
        with TraceWriter(p, env, replace=True) as w:
            w.append(d, -1.0)
    other = tmp_path / "notes.mcap"
    other.write_text("my notes")
    with pytest.raises(TraceError):
        TraceWriter(other, env, replace=True)
    assert other.read_text() == "my notes"
