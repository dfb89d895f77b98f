"""Writing traces never destroys what is not a trace, never leaves half a trace in place of
a whole one, and lets one writer at a time at a trace (issue 15, item 3)."""
from __future__ import annotations

import json
import multiprocessing
import os
import signal
import stat
import subprocess
import sys

import numpy as np
import pytest

from certexplain.trace import TraceError, TraceWriter, is_trace, open_trace

from conftest import CONSTRUCTION, CONSTRUCTION_BASE as BASE, ROOT
from hostile import cli

SCENARIO = ROOT / "scenarios" / "forklift_occlusion.toml"


def write(env, path, n=5, x=4.0, **kw):
    with TraceWriter(path, env, **kw) as w:
        for i in range(n):
            w.append(env.decide(dict(BASE, **{"human.x": x})), t=float(i))


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".lock") or ".tmp" in p.name)


# never clobber ------------------------------------------------------------------
def test_simulate_keeps_a_file_that_is_not_a_trace(tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("my shift notes\n")
    r = cli("simulate", CONSTRUCTION, SCENARIO, "--trace", notes)
    assert r.clean_error and "not a certexplain trace" in r.err and "--force" in r.err, r.err
    assert notes.read_text() == "my shift notes\n"
    r = cli("simulate", CONSTRUCTION, SCENARIO, "--trace", notes, "--force")
    assert r.rc == 0, r.err
    assert is_trace(notes) and len(open_trace(notes).records()) == 401
    assert leftovers(tmp_path) == []


def test_simulate_replaces_its_own_trace_and_an_empty_file(tmp_path):
    p = tmp_path / "t.jsonl"
    p.write_text("")
    assert cli("simulate", CONSTRUCTION, SCENARIO, "--trace", p).rc == 0
    first = p.read_bytes()
    assert cli("simulate", CONSTRUCTION, SCENARIO, "--trace", p).rc == 0
    assert p.read_bytes() == first                      # a new run, the same trace


@pytest.mark.parametrize("where", ["directory", "device"])
def test_never_replaces_a_directory_or_a_device(tmp_path, where):
    path = tmp_path if where == "directory" else "/dev/null"
    for extra in ([], ["--force"]):
        r = cli("simulate", CONSTRUCTION, SCENARIO, "--trace", path, *extra)
        assert r.clean_error and ("directory" in r.err or "not a regular file" in r.err), r.err
    assert os.path.exists("/dev/null") and stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_append_mode_refuses_a_foreign_file_too(construction, tmp_path):
    p = tmp_path / "data.csv"
    p.write_text("a,b\n1,2\n")
    with pytest.raises(TraceError, match="not a certexplain trace"):
        TraceWriter(p, construction)
    assert p.read_text() == "a,b\n1,2\n"
    write(construction, p, force=True)
    assert len(open_trace(p, construction).records()) == 5


def test_missing_folder_is_a_clear_error(tmp_path):
    r = cli("simulate", CONSTRUCTION, SCENARIO, "--trace", tmp_path / "no" / "t.jsonl")
    assert r.clean_error and "does not exist" in r.err


# atomic replacement ---------------------------------------------------------------
def test_a_failed_run_leaves_the_old_trace_untouched(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    write(construction, p, n=3)
    before = p.read_bytes()
    with pytest.raises(RuntimeError):
        with TraceWriter(p, construction, replace=True) as w:
            w.append(construction.decide(BASE), t=0.0)
            assert p.read_bytes() == before                 # not visible before commit
            raise RuntimeError("controller crashed")
    assert p.read_bytes() == before and leftovers(tmp_path) == []


def test_a_killed_writer_leaves_the_old_trace_and_does_not_block_the_next(tmp_path, construction):
    p = tmp_path / "t.jsonl"
    write(construction, p, n=3)
    before = p.read_bytes()
    code = f"""
import os, signal
from certexplain import load
from certexplain.trace import TraceWriter
env = load({str(CONSTRUCTION)!r})
w = TraceWriter({str(p)!r}, env, replace=True)
w.append(env.decide({BASE!r}), t=0.0)
os.kill(os.getpid(), signal.SIGKILL)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == -signal.SIGKILL
    assert p.read_bytes() == before
    assert any(".tmp" in n for n in leftovers(tmp_path))     # the dead writer's debris...
    write(construction, p, n=2, replace=True)                 # ...does not block, and is swept
    assert len(open_trace(p).records()) == 2 and leftovers(tmp_path) == []


def test_replacing_keeps_mode_and_symbolic_links(construction, tmp_path):
    real = tmp_path / "real.jsonl"
    write(construction, real, n=1)
    os.chmod(real, 0o640)
    link = tmp_path / "link.jsonl"
    link.symlink_to(real)
    write(construction, link, n=4, replace=True)
    assert link.is_symlink() and len(open_trace(real).records()) == 4
    assert stat.S_IMODE(os.stat(real).st_mode) == 0o640


# appending ----------------------------------------------------------------------------
def test_appending_keeps_time_order(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    write(construction, p, n=3)                                  # t = 0, 1, 2
    with TraceWriter(p, construction) as w:
        with pytest.raises(TraceError, match="time order"):
            w.append(construction.decide(BASE), t=1.5)
        for bad in (float("nan"), float("inf"), "3", True):
            with pytest.raises(TraceError):
                w.append(construction.decide(BASE), t=bad)
        w.append(construction.decide(BASE), t=2)
        w.append(construction.decide(BASE), t=np.float64(2.5))
    assert [r["t"] for r in open_trace(p).records()] == [0.0, 1.0, 2.0, 2, 2.5]


def test_appending_after_a_torn_line_drops_the_fragment(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    write(construction, p, n=3)
    with open(p, "a") as f:
        f.write('{"t": 3.0, "state": {"human.x"')                # a crashed writer's last words
    with TraceWriter(p, construction) as w:
        w.append(construction.decide(BASE), t=4.0)
    tr = open_trace(p, construction)
    assert [r["t"] for r in tr.records()] == [0.0, 1.0, 2.0, 4.0] and tr.warnings == []


# one writer at a time --------------------------------------------------------------
def test_a_second_writer_fails_at_once_naming_the_holder(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    with TraceWriter(p, construction, replace=True) as w:
        w.append(construction.decide(BASE), t=0.0)
        for replace in (True, False):            # refused, not waited for
            with pytest.raises(TraceError, match=f"being written by process {os.getpid()}"):
                TraceWriter(p, construction, replace=replace)
    assert leftovers(tmp_path) == []
    assert len(open_trace(p).records()) == 1


def test_a_stale_lock_file_does_not_block(construction, tmp_path):
    p = tmp_path / "t.jsonl"
    (tmp_path / "t.jsonl.lock").write_text("999999\n")        # left by a killed writer
    write(construction, p, n=2)
    assert len(open_trace(p).records()) == 2 and leftovers(tmp_path) == []


def _writer(path, spec, ident, barrier, replace, results, done):
    from certexplain import load
    env = load(spec)
    barrier.wait()
    try:
        with TraceWriter(path, env, replace=replace) as w:
            for i in range(100):
                w.append(env.decide(dict(BASE, **{"human.x": float(ident)})), t=float(i))
            done.wait(60)                      # hold the lock until every other writer tried
        results.put((ident, "ok"))
    except TraceError as e:
        results.put((ident, str(e)))


@pytest.mark.parametrize("replace", [True, False], ids=["replace", "append"])
def test_eight_concurrent_writers(tmp_path, replace, construction):
    p = tmp_path / "t.jsonl"
    if not replace:
        write(construction, p, n=1, x=-1.0)
    ctx = multiprocessing.get_context("fork")
    barrier, results, done = ctx.Barrier(8), ctx.Queue(), ctx.Event()
    procs = [ctx.Process(target=_writer, args=(str(p), str(CONSTRUCTION), i + 10, barrier, replace,
                                               results, done)) for i in range(8)]
    for q in procs:
        q.start()
    refused = [results.get(timeout=60) for _ in range(7)]      # the seven that lost the lock
    done.set()
    for q in procs:
        q.join(60)
    assert all(q.exitcode == 0 for q in procs)
    outcome = dict(refused + [results.get(timeout=5)])
    winners = [i for i, r in outcome.items() if r == "ok"]
    assert len(winners) == 1, outcome
    assert all("is being written by" in r for i, r in outcome.items() if i not in winners)
    recs = open_trace(p, construction).records()
    xs = [r["state"]["human.x"] for r in recs]
    assert xs == ([] if replace else [-1.0]) + [float(winners[0])] * 100
    assert [r["t"] for r in recs] == ([] if replace else [0.0]) + [float(i) for i in range(100)]
    assert leftovers(tmp_path) == []


def test_eight_concurrent_simulate_commands(tmp_path):
    p = tmp_path / "t.jsonl"
    procs = [subprocess.Popen([sys.executable, "-m", "certexplain.cli", "simulate", str(CONSTRUCTION),
                               str(SCENARIO), "--trace", str(p)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(8)]
    outs = [(q.wait(120), q.stderr.read()) for q in procs]
    for q in procs:
        q.stdout.close()
        q.stderr.close()
    assert all(rc == 0 or (rc == 2 and "being written by" in err and "Traceback" not in err)
               for rc, err in outs), outs
    assert any(rc == 0 for rc, _ in outs)
    recs = open_trace(p).records()                              # whole, valid, one run's
    assert len(recs) == 401 and [r["t"] for r in recs] == sorted(r["t"] for r in recs)
    ref = tmp_path / "ref.jsonl"
    assert cli("simulate", CONSTRUCTION, SCENARIO, "--trace", ref).rc == 0
    assert p.read_bytes() == ref.read_bytes()
    assert leftovers(tmp_path) == []
    json.loads(p.read_text().splitlines()[-1])
