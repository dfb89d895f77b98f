"""`replay` gives what deciding every recorded tick one at a time with `Envelope.decide`
gives (changes, bindings, minimum margins), from JSON Lines and Parquet, in one slice or
many, on local threads or a Dask cluster."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

pytest.importorskip("pyarrow")

import certexplain  # noqa: E402
from certexplain.fleet import columns as columns_mod  # noqa: E402
from certexplain.fleet.columns import plan  # noqa: E402
from certexplain.fleet.errors import ReplayError  # noqa: E402
from certexplain.fleet.replay import replay  # noqa: E402
from certexplain.state import flatten  # noqa: E402
from certexplain.trace import TraceError, TraceWriter, open_trace  # noqa: E402

from conftest import CONSTRUCTION, CONSTRUCTION_BASE, SPECS  # noqa: E402
from fleetspec import cell, run_cli, states  # noqa: E402


def record(env, path, pairs, t0=0.0):
    """A trace as the robot's controller records it (one controller stepped through)."""
    ctl = env.controller()
    with TraceWriter(path, env) as w:
        for i, (s, req) in enumerate(pairs):
            t = round(t0 + i * 0.1, 9)
            w.append(ctl.step({**s, "t": t}, request=req), t)
    return str(path)


def brute_force(env, paths):
    """Every recorded tick re-decided one at a time with Envelope.decide."""
    changes, binding, undefined = [], Counter(), Counter()
    best = {}
    ticks = 0
    for p in paths:
        for tick, rec in enumerate(open_trace(p)):
            ticks += 1
            state = {k: v for k, v in flatten(rec["state"]).items() if k in env.spec.variables}
            d = env.decide(state, request=rec["request"])
            if d.behaviour != rec["behaviour"]:
                changes.append({"trace": p, "t": rec["t"], "recorded": rec["behaviour"], "now": d.behaviour,
                                "binding": list(d.binding), "request": rec["request"], "tick": tick})
            binding.update(d.binding)
            for c, m in d.margins.items():
                if not math.isfinite(m):
                    undefined[c] += 1
                elif c not in best or m < best[c]["margin"]:
                    best[c] = {"margin": m, "trace": p, "t": rec["t"]}
    mins = {c: best.get(c, {"margin": None, "trace": None, "t": None}) for c in env.constraint_ids}
    return {"ticks": ticks, "traces": len(paths), "changed": len(changes), "changes": changes,
            "binding_counts": {c: binding[c] for c in env.constraint_ids}, "min_margins": mins,
            "undefined_margins": {c: n for c, n in undefined.items() if n}}


def same(got: dict, want: dict):
    for k in want:
        assert got[k] == want[k], k


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """Two cell traces (bad readings of every kind, three requests) in both formats, and a
    changed envelope (a larger clearance, a stricter visibility)."""
    d = tmp_path_factory.mktemp("fleet")
    env = certexplain.load(cell(d))
    paths = []
    for k in range(2):
        pairs = states(env.spec, 700, seed=k, bad=0.1)
        paths.append(record(env, d / f"r{k}.jsonl", pairs, t0=k * 1000))
        paths.append(record(env, d / f"r{k}.parquet", pairs, t0=k * 1000))
    return env, certexplain.load(cell(d, d_min=1.5, v_min=0.7)), paths


def test_unchanged_envelope_changes_nothing(fleet):
    env, _, paths = fleet
    r = replay(env, paths).to_json()
    assert r["ticks"] == 2800 and r["changed"] == 0 and r["traces"] == 4
    same(r, brute_force(env, paths))


def test_changed_envelope_matches_tick_by_tick(fleet):
    _, env2, paths = fleet
    r = replay(env2, paths).to_json()
    want = brute_force(env2, paths)
    assert 100 < want["changed"] < 2000
    same(r, want)
    assert {c["request"] for c in r["changes"]} == {None, "assist", "slow"}


def test_episodes_are_runs_of_one_change(construction, tmp_path):
    vis = [0.9] * 5 + [0.65] * 4 + [0.9] * 3 + [0.65] * 2 + [0.3] * 2
    p = record(construction, tmp_path / "t.jsonl",
               [(dict(CONSTRUCTION_BASE, **{"env.visibility": v}), None) for v in vis])
    r = replay(changed_construction(tmp_path), [p]).to_json()
    assert [c["tick"] for c in r["changes"]] == [5, 6, 7, 8, 12, 13]
    assert [(e["from"], e["to"], e["ticks"], e["recorded"], e["now"], e["binding"]) for e in r["episodes"]] == [
        (0.5, 0.8, 4, "continue", "slow", ["visibility"]), (1.2, 1.3, 2, "continue", "slow", ["visibility"])]


def test_slices_do_not_change_the_answer(fleet):
    _, env2, paths = fleet
    whole = replay(env2, paths).to_json()
    for rows, size in ((64, 10_000), (1, 700)):
        slices = plan(paths, rows=rows, size=size)
        assert len(slices) > 8
        assert replay(env2, paths, slices=slices, workers=2).to_json() == whole


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """A construction trace with every reading well typed (pyarrow's JSON reader takes it)."""
    d = tmp_path_factory.mktemp("clean")
    env = certexplain.load(CONSTRUCTION)
    import random
    r = random.Random(5)
    pairs = []
    for i in range(1500):
        s = dict(CONSTRUCTION_BASE, **{"human.x": r.uniform(-3, 6), "human.y": r.uniform(-2, 2),
                                       "env.visibility": r.uniform(0.2, 1.0), "robot.speed": r.uniform(0, 1),
                                       "human.side": r.choice(["left", "right"]), "human.guiding": r.random() < 0.5})
        if i % 97 == 0:
            del s["human.guiding"]                      # a missing bool reading
        pairs.append((s, r.choice([None, None, "manual_follow"])))
    return env, record(env, d / "c.jsonl", pairs)


def changed_construction(tmp_path):
    """The shipped construction-v2 (a 2.0 m clearance, visibility 0.7): it keeps no memory,
    so replay decides it in batches (a spec with memory steps one controller a trace)."""
    env = certexplain.load(SPECS / "construction-v2.toml")
    assert getattr(env, "temporal", None) is None
    return env


def test_json_lines_fast_and_exact_readers_agree(clean, fleet, monkeypatch, tmp_path):
    env, path = clean
    env2 = changed_construction(tmp_path)
    [s] = plan([path])
    cols = columns_mod.read_slice(s, env.spec)
    assert columns_mod._jsonl_arrow(columns_mod._span(s)[1], env.spec) is not None    # fast path taken
    assert "human.guiding" in cols.bad_bool
    _, _, fleet_paths = fleet
    [s2] = plan([fleet_paths[0]])
    assert columns_mod._jsonl_arrow(columns_mod._span(s2)[1], fleet[0].spec) is None   # mixed types: exact
    fast = replay(env2, [path]).to_json()
    monkeypatch.setattr(columns_mod, "have_pyarrow", lambda: False)
    exact = replay(env2, [path]).to_json()
    assert fast == exact
    same(fast, brute_force(env2, [path]))


def test_nested_states_and_unknown_keys_in_json_lines(clean, tmp_path):
    """A hand-written trace may nest state objects or carry keys no variable has."""
    env, path = clean
    lines = open(path).read().splitlines()
    first = json.loads(lines[1])
    first["state"]["human.height"] = 1.8
    lines[1] = json.dumps(first)
    rec = json.loads(lines[50])
    flat = rec["state"]
    rec["state"] = {"human": {k.split(".")[1]: v for k, v in flat.items() if k.startswith("human.")},
                    **{k: v for k, v in flat.items() if not k.startswith("human.")}}
    lines[50] = json.dumps(rec)
    p = tmp_path / "hand.jsonl"
    p.write_text("\n".join(lines) + "\n")
    env2 = changed_construction(tmp_path)
    r = replay(env2, [str(p)]).to_json()
    same(r, brute_force(env2, [str(p)]))
    assert r["ignored_variables"] == ["human.height"]
    assert replay(env, [str(p)]).to_json()["changed"] == 0


def test_torn_last_line_and_corrupt_lines(construction, tmp_path):
    p = record(construction, tmp_path / "t.jsonl", [(CONSTRUCTION_BASE, None)] * 10)
    with open(p, "a") as f:
        f.write('{"t": 1.0, "state": {"human.x"')
    r = replay(construction, [p]).to_json()
    assert r["ticks"] == 10 and "torn last record ignored" in r["warnings"][0]
    lines = open(p).read().splitlines()
    lines[4] = "{not json"
    (tmp_path / "c.jsonl").write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(TraceError, match=r"c.jsonl:5: corrupt record"):
        replay(construction, [str(tmp_path / "c.jsonl")])


def test_a_request_the_envelope_lacks_is_bad_input(fleet, tmp_path):
    env, _, paths = fleet
    text = open(cell(tmp_path)).read()
    line = 'assist = { requires = ["bench", "sensor_ok"], fallback = "slow" }\n'
    assert line in text
    (tmp_path / "no_assist.toml").write_text(text.replace(line, ""))
    env2 = certexplain.load(tmp_path / "no_assist.toml")
    for p in paths[:2]:
        with pytest.raises(ReplayError, match="records requests for 'assist', which envelope"):
            replay(env2, [p])


def test_foreign_trace_is_reported_not_guessed(construction, fleet, tmp_path):
    env, _, _ = fleet
    p = record(env, tmp_path / "cell.parquet", [(s, None) for s, _ in states(env.spec, 50)])
    r = replay(construction, [p]).to_json()
    assert r["ignored_variables"] == sorted(set(env.spec.variables) - set(construction.spec.variables))
    assert "recorded under envelope 'fleet-test-cell'" in r["warnings"][0]
    assert r["binding_counts"]["proximity"] == r["ticks"]          # nothing to read: fail-safe


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, host="127.0.0.1",
                                  protocol="tcp", dashboard_address=None) as c:
        yield c


def changed_spec(paths):
    return next(p for p in sorted(os.scandir(os.path.dirname(paths[0])), key=lambda e: e.name)
                if p.name.startswith("cell-d_min")).path


def basenames(r: dict) -> dict:
    """The answer with trace paths as file names (a Dask replay resolves them)."""
    r = json.loads(json.dumps(r))
    for c in r["changes"] + r["episodes"]:
        c["trace"] = os.path.basename(c["trace"])
    for m in r["min_margins"].values():
        m["trace"] = m["trace"] and os.path.basename(m["trace"])
    for x in r["recordings"]:
        x["trace"] = os.path.basename(x["trace"])
    return r


def test_dask_gives_the_same_answer(fleet, cluster):
    from distributed import Client
    _, env2, paths = fleet
    local = replay(env2, paths, explain=2).to_json()
    with Client(cluster.scheduler_address) as client:
        remote = replay(env2, paths, client=client, spec_text=open(changed_spec(paths)).read(), explain=2,
                        slices=plan(paths, rows=200, size=20_000)).to_json()
    assert basenames(remote) == basenames(local)
    assert local["changed"] > 100 and "why" in local["changes"][1]
    with Client(cluster.scheduler_address) as client:                 # workers load another spec
        with pytest.raises(ReplayError, match="a Dask worker loads this spec with digest"):
            replay(env2, paths[:1], client=client, spec_text=open(cell(Path(paths[0]).parent)).read())




def test_cli(fleet, cluster, tmp_path, capsys):
    _, env2, paths = fleet
    spec = changed_spec(paths)
    rc, out, err = run_cli(capsys, "replay", spec, *paths[:2], "--json", "--explain", "2")
    assert rc == 0 and err == "", err
    j = json.loads(out)
    assert {"ticks", "traces", "changed", "changes", "binding_counts", "min_margins"} <= set(j)
    assert set(j["changes"][0]) >= {"trace", "t", "recorded", "now", "binding"}
    assert "why" in j["changes"][0] and "why" in j["changes"][1] and "why" not in j["changes"][2]
    assert j["changes"][0]["why"]["behaviour"] == j["changes"][0]["now"]
    rc, out2, err = run_cli(capsys, "replay", spec, *paths[:2], "--json", "--explain", "2", "--scheduler", cluster.scheduler_address)
    assert rc == 0, err
    assert basenames(json.loads(out2)) == basenames(j)
    rc, out, err = run_cli(capsys, "replay", spec, *paths[:2])
    assert rc == 0 and "decision(s) change" in out and "recorded -> now" in out
    rc, _, err = run_cli(capsys, "replay", spec, tmp_path / "none.jsonl")
    assert rc == 2 and "no such trace" in err
    rc, _, err = run_cli(capsys, "replay", spec, paths[0], "--explain", "-1")
    assert rc == 2 and "expected 0 or more" in err
    rc, _, err = run_cli(capsys, "replay", spec, paths[0], "--scheduler", "tcp://127.0.0.1:1")
    assert rc == 2 and "cannot reach the Dask scheduler" in err and "Traceback" not in err


def on_a_terminal(args: list) -> tuple[int, str]:
    """Run the CLI with stderr on an 80-column pseudo-terminal; (exit code, what it showed)."""
    import fcntl
    import pty
    import struct
    import termios
    import threading
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    shown = []

    def read():
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:
                return
            if not chunk:
                return
            shown.append(chunk)
    reader = threading.Thread(target=read)
    reader.start()
    p = subprocess.run([sys.executable, "-m", "certexplain.cli", *map(str, args)],
                       stdout=subprocess.PIPE, stderr=slave, text=True)
    os.close(slave)
    reader.join(10)
    os.close(master)
    return p.returncode, b"".join(shown).decode(errors="replace")


def test_progress_bar_on_a_terminal_not_under_json(fleet):
    _, _, paths = fleet
    rc, shown = on_a_terminal(["replay", changed_spec(paths), *paths])
    assert rc == 0 and "replay" in shown and "4/4" in shown, shown
    rc, shown = on_a_terminal(["replay", changed_spec(paths), *paths, "--json"])
    assert rc == 0 and shown == ""


def test_progress_bar_only_on_a_terminal(capsys):
    from certexplain.commands.fleet_cmds import _Bar
    bar = _Bar(enabled=True)
    bar.total(3)
    for _ in range(3):
        bar(100)
    bar.close()
    assert "replay" in capsys.readouterr().err
    quiet = _Bar(enabled=False)
    quiet.total(3)
    quiet(100)
    quiet.close()
    assert capsys.readouterr().err == ""
