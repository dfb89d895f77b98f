"""The log path's limits and outputs: ingest refuses what it would not finish (too many
ticks, a gap too long, rates and ages no clock can count) with exit 2 and OUT as it was;
every trace and certificate is written whole or not at all (failure, SIGINT, full disk);
one writer at a time for Parquet as for JSON Lines; and ingest decides with memory."""
from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rosbags")
pytest.importorskip("pyarrow")

import certexplain  # noqa: E402
from certexplain.fleet import ingest as ingest_mod  # noqa: E402
from certexplain.fleet.ingest import MAX_GAP, MAX_TICKS, ingest  # noqa: E402
from certexplain.fleet.mapping import load_mapping  # noqa: E402
from certexplain.trace import TraceError, TraceWriter, open_trace  # noqa: E402

from conftest import CONSTRUCTION, SPECS  # noqa: E402
from fleetbags import MS, scalar, store, write  # noqa: E402
from fleetspec import run_cli  # noqa: E402
from test_fleet_ingest import MAPPING, messages  # noqa: E402


def _files(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


def _ingest_cli(capsys, tmp_path, bag, mapping_text, out):
    (tmp_path / "map.toml").write_text(mapping_text)
    return run_cli(capsys, "ingest", CONSTRUCTION, bag, "--map", tmp_path / "map.toml", "--trace", out)


@pytest.mark.parametrize("suffix", [".jsonl", ".parquet"])
def test_a_stray_message_far_later_is_refused_before_writing(tmp_path, capsys, suffix):
    topics = messages(False)
    ts = store()
    topics["/perception/visibility"][1].append((10**9 * 10**9, scalar(ts, "std_msgs/msg/Float64", 0.9)))
    bag = write(tmp_path / "bag", "mcap", topics)
    out = tmp_path / "out" / f"t{suffix}"
    out.parent.mkdir()
    rc, _, err = _ingest_cli(capsys, tmp_path, bag, MAPPING, out)
    assert rc == 2 and "Traceback" not in err
    assert f"more than ingest writes ({MAX_TICKS:,})" in err and str(bag) in err
    assert _files(out.parent) == []


@pytest.mark.parametrize("suffix", [".jsonl", ".parquet"])
def test_a_gap_longer_than_ingest_fills_leaves_no_trace(tmp_path, capsys, suffix):
    """Two hours of silence (within the tick limit): refused mid-stream, after ticks were
    written to the temporary file; OUT stays absent and no temporary file is left."""
    topics = messages(False)
    ts = store()
    late = int((MAX_GAP + 3600) * 1e9)
    topics["/perception/visibility"][1].append((late, scalar(ts, "std_msgs/msg/Float64", 0.9)))
    bag = write(tmp_path / "bag", "mcap", topics)
    out = tmp_path / "out" / f"t{suffix}"
    out.parent.mkdir()
    rc, _, err = _ingest_cli(capsys, tmp_path, bag, MAPPING, out)
    assert rc == 2 and "Traceback" not in err
    assert f"more than the longest gap ingest fills ({MAX_GAP:g} s)" in err
    assert _files(out.parent) == []


@pytest.mark.parametrize("old, new, message", [
    ("rate = 10.0 ", "rate = 1e9 ", "rate must be between 0.001 and 10000 ticks per second, got 1000000000.0"),
    ("rate = 10.0 ", "rate = 1e308 ", "rate must be between 0.001 and 10000 ticks per second"),
    ("rate = 10.0 ", "rate = 1e-300 ", "rate must be between 0.001 and 10000 ticks per second"),
    ("max_age = 0.5 ", "max_age = 1e308 ", "max_age must be between 0 and 86400 seconds"),
    ('field = "data" }\n"env.occluder"', 'field = "data", max_age = 1e308 }\n"env.occluder"',
     "max_age must be at most 86400 seconds"),
])
def test_rates_and_ages_beyond_the_limits_name_the_line(tmp_path, capsys, old, new, message):
    bag = write(tmp_path / "bag", "mcap", messages(False))
    text = MAPPING.replace(old, new)
    assert text != MAPPING
    out = tmp_path / "t.parquet"
    rc, _, err = _ingest_cli(capsys, tmp_path, bag, text, out)
    assert rc == 2 and "Traceback" not in err and message in err, err
    assert "map.toml:" in err and not out.exists()


@pytest.mark.parametrize("suffix", [".jsonl", ".parquet"])
def test_an_interrupted_ingest_leaves_no_trace(tmp_path, monkeypatch, suffix):
    """SIGINT (KeyboardInterrupt) mid-run: OUT absent, no temporary file, no lock left."""
    env = certexplain.load(CONSTRUCTION)
    bag = write(tmp_path / "bag", "mcap", messages(False))
    (tmp_path / "map.toml").write_text(MAPPING)
    mapping = load_mapping(tmp_path / "map.toml", env.spec)
    from certexplain.fleet.columnar import ParquetTraceWriter
    cls = TraceWriter if suffix == ".jsonl" else ParquetTraceWriter
    real = cls.append
    calls = []

    def append(self, d, t):
        calls.append(t)
        if len(calls) == 30:
            raise KeyboardInterrupt
        return real(self, d, t)
    monkeypatch.setattr(cls, "append", append)
    out = tmp_path / "out" / f"t{suffix}"
    out.parent.mkdir()
    with pytest.raises(KeyboardInterrupt):
        ingest(env, bag, mapping, out)
    assert _files(out.parent) == []


def test_sigint_to_an_ingest_process(tmp_path):
    """A real SIGINT to a running `certexplain ingest`: exit, and OUT absent."""
    import signal
    import time
    topics = messages(False)
    bag = write(tmp_path / "bag", "mcap", topics)
    (tmp_path / "map.toml").write_text(MAPPING.replace("rate = 10.0 ", "rate = 20.0 "))
    out = tmp_path / "out" / "t.jsonl"
    out.parent.mkdir()
    script = (
        "import sys, certexplain.fleet.ingest as m\n"
        "real = m.TraceWriter.append\n"
        "def slow(self, d, t):\n"
        "    if t >= 1.0:\n"
        "        open(sys.argv[1], 'w').close()\n"
        "        import time\n"
        "        time.sleep(60)\n"
        "    return real(self, d, t)\n"
        "m.TraceWriter.append = slow\n"
        "from certexplain.cli import main\n"
        "sys.exit(main(sys.argv[2:]))\n")
    ready = tmp_path / "ready"
    proc = subprocess.Popen([sys.executable, "-c", script, str(ready), "ingest", str(CONSTRUCTION), str(bag),
                             "--map", str(tmp_path / "map.toml"), "--trace", str(out)],
                            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    while not ready.exists() and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    assert any(n.endswith(".tmp") for n in _files(out.parent))     # ticks are being written
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0
    assert _files(out.parent) == [], err


def test_append_mode_still_flushes_every_line(tmp_path):
    """Appending (simulate on a robot, TraceWriter's default) keeps its per-line flush: an
    interrupted writer leaves every record written so far, readable."""
    env = certexplain.load(CONSTRUCTION)
    p = tmp_path / "live.jsonl"
    ctl = env.controller()
    from conftest import CONSTRUCTION_BASE
    w = TraceWriter(p, env)
    for i in range(5):
        w.append(ctl.step({**CONSTRUCTION_BASE, "t": 0.1 * i}), 0.1 * i)
        assert len(list(open_trace(p))) == i + 1          # on disk before the next tick
    w.discard()


@pytest.mark.parametrize("suffix", [".jsonl", ".parquet"])
def test_one_writer_at_a_time(tmp_path, suffix):
    env = certexplain.load(CONSTRUCTION)
    p = tmp_path / f"t{suffix}"
    first = TraceWriter(p, env, replace=True)
    with pytest.raises(TraceError, match=rf"being written by process {os.getpid()} \(lock t{suffix}.lock\)"):
        TraceWriter(p, env, replace=True)
    first.close()
    assert open_trace(p).header["digest"] == env.digest
    assert not Path(str(p) + ".lock").exists()


def test_two_ingests_to_one_parquet_trace(tmp_path, capsys):
    """The second of two ingests to one OUT fails (exists, or locked); one trace, whole."""
    bag = write(tmp_path / "bag", "mcap", messages(False))
    (tmp_path / "map.toml").write_text(MAPPING)
    out = tmp_path / "t.parquet"
    env = certexplain.load(CONSTRUCTION)
    mapping = load_mapping(tmp_path / "map.toml", env.spec)
    holder = TraceWriter(out, env, replace=True)          # an ingest in progress
    with pytest.raises(TraceError, match="being written by process"):
        ingest(env, bag, mapping, out)
    holder.discard()
    assert not out.exists()
    ingest(env, bag, mapping, out)
    rc, _, err = run_cli(capsys, "ingest", CONSTRUCTION, bag, "--map", tmp_path / "map.toml", "--trace", out)
    assert rc == 2 and "exists already" in err
    assert len(open_trace(out)) == 60


@pytest.mark.parametrize("suffix", [".jsonl", ".parquet"])
def test_a_failed_writer_leaves_the_old_trace(tmp_path, suffix):
    env = certexplain.load(CONSTRUCTION)
    from conftest import CONSTRUCTION_BASE
    p = tmp_path / f"t{suffix}"
    with TraceWriter(p, env, replace=True) as w:
        w.append(env.controller().step({**CONSTRUCTION_BASE, "t": 0.0}), 0.0)
    before = p.read_bytes()
    with pytest.raises(RuntimeError):
        with TraceWriter(p, env, replace=True) as w:
            w.append(env.controller().step({**CONSTRUCTION_BASE, "t": 0.0}), 0.0)
            raise RuntimeError("the run failed")
    assert p.read_bytes() == before and _files(tmp_path) == [p.name]


class _FullDisk:
    """A file that takes `room` bytes, then fails as a full disk does."""

    def __init__(self, f, room: int):
        self._f, self._room = f, room

    def write(self, s):
        if len(s) > self._room:
            raise OSError(errno.ENOSPC, "No space left on device")
        self._room -= len(s)
        return self._f.write(s)

    def __getattr__(self, name):
        return getattr(self._f, name)


def test_full_disk_during_a_json_lines_ingest(tmp_path, monkeypatch, capsys):
    import certexplain.outfile as outfile
    real = os.fdopen
    monkeypatch.setattr(outfile.os, "fdopen", lambda *a, **k: _FullDisk(real(*a, **k), 20_000))
    bag = write(tmp_path / "bag", "mcap", messages(False))
    out = tmp_path / "out" / "t.jsonl"
    out.parent.mkdir()
    rc, _, err = _ingest_cli(capsys, tmp_path, bag, MAPPING, out)
    assert rc == 2 and "Traceback" not in err
    assert "cannot write the trace: No space left on device" in err
    assert _files(out.parent) == []


@pytest.fixture
def tiny_disk(tmp_path):
    """A 96 KiB tmpfs (needs root and mount; skipped where the machine does not allow it)."""
    d = tmp_path / "tiny"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(d)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield d
    finally:
        subprocess.run(["umount", str(d)], capture_output=True)


@pytest.mark.parametrize("suffix", [".jsonl", ".parquet"])
def test_full_disk_for_real(tiny_disk, tmp_path, capsys, suffix):
    """ingest and simulate on a full tmpfs: exit 2, a clear message, nothing left behind."""
    topics = messages(False)
    ts = store()
    topics["/perception/visibility"][1].extend(
        (6000 * MS + i * 100 * MS, scalar(ts, "std_msgs/msg/Float64", 0.9)) for i in range(3000))
    bag = write(tmp_path / "bag", "mcap", topics)
    _fill(tiny_disk, 88 * 1024)                      # about 8 KiB left: less than either trace
    out = tiny_disk / f"t{suffix}"
    rc, _, err = _ingest_cli(capsys, tmp_path, bag, MAPPING.replace("rate = 10.0 ", "rate = 20.0 "), out)
    assert rc == 2 and "Traceback" not in err, err
    assert "No space left on device" in err
    assert _files(tiny_disk) == ["filler"]


def _fill(d: Path, size: int) -> Path:
    """A file of `size` bytes (or as many as fit) in d."""
    filler = d / "filler"
    with open(filler, "wb") as f:
        try:
            f.write(b"x" * size)
        except OSError:
            pass
    return filler


def test_prove_out_on_a_full_disk_leaves_no_empty_certificate(tiny_disk, capsys):
    filler = _fill(tiny_disk, 92 * 1024)
    rc, _, err = run_cli(capsys, "prove", SPECS / "palletizing.toml", "--out", tiny_disk, "--timeout", "30")
    assert rc == 2 and "Traceback" not in err, err
    assert "No space left on device" in err
    left = [p for p in tiny_disk.rglob("*") if p.is_file() and p != filler]
    assert all(p.stat().st_size > 0 for p in left)
    assert not [p for p in left if p.name.endswith(".tmp")]


def test_ingest_decides_with_memory(tmp_path):
    """A visibility dip, then a clear view: the settling time (P.t_settle = 2 s) keeps
    `slow` after the view clears, as one controller stepped through the ticks does; every
    tick decided as a first tick would say `continue` there."""
    env = certexplain.load(CONSTRUCTION)
    topics = messages(False)
    ts = store()
    vis = [(i * 100 * MS, scalar(ts, "std_msgs/msg/Float64", 0.5 if 10 <= i < 20 else 0.95)) for i in range(60)]
    topics["/perception/visibility"] = ("std_msgs/msg/Float64", vis)
    topics["/perception/occluder"] = ("std_msgs/msg/String", [(i * 500 * MS, scalar(ts, "std_msgs/msg/String", "none"))
                                                              for i in range(12)])
    bag = write(tmp_path / "bag", "mcap", topics)
    (tmp_path / "map.toml").write_text(MAPPING)
    for out in ("t.jsonl", "t.parquet"):
        ingest(env, bag, load_mapping(tmp_path / "map.toml", env.spec), tmp_path / out)
        recs = list(open_trace(tmp_path / out, env))
        ctl = env.controller()
        assert [r["behaviour"] for r in recs] == [ctl.step(dict(r["state"])).behaviour for r in recs]
        settling = [r for r in recs if 2.0 <= r["t"] < 4.0 and r["behaviour"] == "slow"
                    and r["state"].get("env.visibility") == 0.95]
        assert len(settling) >= 5
        firsts = {env.decide({k: v for k, v in r["state"].items() if k != "t"}).behaviour for r in settling}
        assert firsts == {"continue"}
        assert all(r["memory"]["clock.started"] for r in recs[1:])
    assert list(open_trace(tmp_path / "t.jsonl")) == list(open_trace(tmp_path / "t.parquet"))


def test_module_limits_are_documented():
    text = (Path(__file__).resolve().parent.parent / "docs" / "fleet.md").read_text()
    assert f"{MAX_TICKS:,}" in text and f"{MAX_GAP:,.0f} s" in text
    assert ingest_mod.MAX_TICKS == MAX_TICKS


def test_a_rate_outside_the_envelopes_dt_is_refused(tmp_path, capsys):
    """specs/construction.toml ticks 0.05 to 0.5 s apart: at 1 Hz every tick after the first
    would have an unusable time (fail-safe for ever), so ingest refuses the mapping."""
    bag = write(tmp_path / "bag", "mcap", messages(False))
    out = tmp_path / "t.jsonl"
    rc, _, err = _ingest_cli(capsys, tmp_path, bag, MAPPING.replace("rate = 10.0 ", "rate = 1.0 "), out)
    assert rc == 2 and "Traceback" not in err
    assert "rate = 1 puts ticks 1 s apart, outside envelope 'construction-beam-transport''s [time] dt = " \
           "[0.05, 0.5]: choose a rate between 2 and 20 ticks per second" in err
    assert not out.exists()
    rc, _, err = _ingest_cli(capsys, tmp_path, bag, MAPPING.replace("rate = 10.0 ", "rate = 20.0 "), out)
    assert rc == 0, err
