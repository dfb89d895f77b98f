"""A trace replayed under its own spec changes nothing: every shipped scenario simulated
into both trace formats and replayed on local threads and on a Dask cluster, a trace with
a second worker listed in `crew`, and the controller's memory recomputed (never decided as
a first tick). The reference is the recording itself: what the controller decided then."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("pyarrow")

import certexplain  # noqa: E402
from certexplain.fleet.recording import restarts  # noqa: E402
from certexplain.fleet.replay import replay  # noqa: E402
from certexplain.trace import TraceWriter, open_trace  # noqa: E402

from conftest import ROOT, SPECS  # noqa: E402
from fleetspec import run_cli  # noqa: E402

SCENARIOS = ROOT / "scenarios"


def spec_of(scenario: Path) -> Path:
    """The shipped spec a shipped scenario runs on."""
    if scenario.name.startswith("palletizing"):
        return SPECS / "palletizing.toml"
    if scenario.name.startswith("crowded_site"):
        return SPECS / "construction-crowd.toml"
    return SPECS / "construction.toml"


def crew_scenario(tmp_path: Path) -> Path:
    """forklift_clears with a second worker 0.5 m from the robot, listed in `crew`."""
    text = (SCENARIOS / "forklift_clears.toml").read_text()
    text = text.replace('spec = "../specs/construction.toml"', f'spec = "{SPECS / "construction.toml"}"')
    old = '"robot.load" = 450.0\n'
    assert old in text
    text = text.replace(old, old + 'crew = [{ id = "dan", x = 10.5, y = 0.0 }]\n', 1)
    p = tmp_path / "crew_close.toml"
    p.write_text(text)
    return p


def cases(tmp_path: Path) -> list[tuple[Path, Path]]:
    pairs = [(spec_of(s), s) for s in sorted(SCENARIOS.glob("*.toml"))]
    return pairs + [(SPECS / "construction.toml", crew_scenario(tmp_path))]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """(spec, [trace paths]) for every shipped scenario and the crew one, both formats."""
    d = tmp_path_factory.mktemp("recorded")
    out = []
    from certexplain.cli import main
    for spec, scenario in cases(d):
        paths = []
        for suffix in (".jsonl", ".parquet"):
            p = d / f"{scenario.stem}{suffix}"
            assert main(["simulate", str(spec), str(scenario), "--trace", str(p)]) == 0
            paths.append(str(p))
        out.append((spec, paths))
    return out


def test_every_shipped_scenario_replays_unchanged_locally(recorded, capsys):
    assert len(recorded) == 5
    for spec, paths in recorded:
        env = certexplain.load(spec)
        r = replay(env, paths).to_json()
        ticks = sum(1 for p in paths for _ in open_trace(p))
        assert r["ticks"] == ticks > 100, (spec, paths)
        assert r["changed"] == 0, (spec, paths, r["changes"][:3])
        assert r["ignored_variables"] == [], (spec, paths)
        assert r["warnings"] == []


def test_both_formats_record_the_same_ticks(recorded):
    for _, (jl, pq) in recorded:
        a, b = list(open_trace(jl)), list(open_trace(pq))
        assert a == b and len(a) > 50


def test_the_crew_trace_lists_its_member_and_memory(recorded):
    spec, paths = recorded[-1]
    for p in paths:
        recs = list(open_trace(p))
        assert all(r["state"]["crew"] == [{"id": "dan", "x": 10.5, "y": 0.0}] for r in recs)
        assert all(r["behaviour"] == "stop" and "crew_proximity" in r["active"] for r in recs)
        assert all(set(r["memory"]) >= {"clock.started", "clock.last"} for r in recs)
        assert recs[5]["memory"]["clock.started"] is True


def test_the_crew_dropped_would_change_decisions(recorded, tmp_path):
    """The invariant is not vacuous: the same ticks without the member list decide otherwise."""
    spec, (jl, _) = recorded[-1]
    env = certexplain.load(spec)
    lines = Path(jl).read_text().splitlines()
    stripped = [lines[0]]
    for line in lines[1:]:
        rec = json.loads(line)
        del rec["state"]["crew"]
        stripped.append(json.dumps(rec))
    p = tmp_path / "nocrew.jsonl"
    p.write_text("\n".join(stripped) + "\n")
    r = replay(env, [str(p)]).to_json()
    assert r["changed"] == len(lines) - 1
    assert {(c["recorded"], c["now"]) for c in r["changes"]} >= {("stop", "slow")}


def test_memory_is_recomputed_not_first_tick(recorded):
    """forklift_clears: the settling time keeps `slow` after the view clears; first-tick
    decisions (no memory) would say `continue` there."""
    spec, paths = next(x for x in recorded if x[1][0].endswith("forklift_clears.jsonl"))
    env = certexplain.load(spec)
    recs = list(open_trace(paths[0]))
    settling = [r for r in recs if r["state"]["env.visibility"] >= 0.6 and r["behaviour"] == "slow"]
    assert len(settling) >= 15
    first_tick = [env.decide({k: v for k, v in r["state"].items() if k != "t"}).behaviour for r in settling]
    assert set(first_tick) == {"continue"}
    assert replay(env, paths).to_json()["changed"] == 0


def test_replay_steps_with_the_recorded_requests_and_restarts(tmp_path):
    """Two runs of one controller appended to one trace: the second run starts afresh
    (its first record's clock has not started) and replays unchanged."""
    env = certexplain.load(SPECS / "construction.toml")
    state = {"robot.speed": 0.0, "robot.x": 10.0, "robot.y": 0.0, "env.visibility": 0.9,
             "env.occluder": "none", "env.occluder_zone": "none", "env.occluder_near": "none",
             "human.x": 18.0, "human.y": -5.0, "human.side": "right", "human.guiding": False,
             "robot.load": 450.0}
    runs = [[0.5] * 5 + [0.9] * 10, [0.9] * 15]
    p = tmp_path / "two.jsonl"
    with TraceWriter(p, env) as w:
        for run, vis in enumerate(runs):
            ctl = env.controller()
            for i, v in enumerate(vis):
                t = round((run * 15 + i) * 0.1, 9)
                w.append(ctl.step({**state, "env.visibility": v, "t": t}), t)
    recs = list(open_trace(p))
    assert [i for i in range(1, len(recs)) if restarts(recs[i - 1], recs[i])] == [15]
    assert [r["behaviour"] for r in recs[5:15]] == ["slow"] * 10          # settling
    assert [r["behaviour"] for r in recs[15:]] == ["continue"] * 15       # a fresh run
    r = replay(env, [str(p)]).to_json()
    assert r["changed"] == 0 and r["ticks"] == 30
    # without the restart, the second run's first tick would read the first run's memory
    for rec in recs:
        rec["memory"]["clock.started"] = True
    q = tmp_path / "one.jsonl"
    q.write_text(p.read_text().splitlines()[0] + "\n" + "".join(json.dumps(x) + "\n" for x in recs))
    assert replay(env, [str(q)]).to_json()["changed"] > 0


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, host="127.0.0.1",
                                  protocol="tcp", dashboard_address=None) as c:
        yield c


def _names(r: dict) -> dict:
    for c in r["changes"]:
        c["trace"] = Path(c["trace"]).name
    for rec in r["recordings"]:
        rec["trace"] = Path(rec["trace"]).name
    for m in r["min_margins"].values():
        if m["trace"]:
            m["trace"] = Path(m["trace"]).name
    return r


def test_every_shipped_scenario_replays_unchanged_on_dask(recorded, cluster):
    from distributed import Client
    with Client(cluster.scheduler_address) as client:
        for spec, paths in recorded:
            env = certexplain.load(spec)
            remote = replay(env, paths, client=client, spec_text=Path(spec).read_text(),
                            spec_name=str(spec)).to_json()
            assert remote["changed"] == 0 and remote["ignored_variables"] == [], spec
            assert _names(remote) == _names(replay(env, paths).to_json())


def test_changed_spec_on_dask_and_local_agree(recorded, cluster, tmp_path):
    """A spec with memory replayed under a changed settling time: the same changes on
    local threads and on Dask, and each is what one controller stepped by hand gives."""
    from distributed import Client
    text = (SPECS / "construction.toml").read_text()
    import re
    m = re.search(r"t_settle\s*=\s*\{ value = ([0-9.]+)", text)
    assert m, "construction.toml declares t_settle"
    changed = text.replace(m.group(0), m.group(0).replace(m.group(1), "3.0"))
    sp = tmp_path / "construction-settle3.toml"
    sp.write_text(changed)
    env = certexplain.load(sp)
    paths = [p for spec, ps in recorded if spec.name == "construction.toml" for p in ps]
    local = replay(env, paths, explain=1).to_json()
    with Client(cluster.scheduler_address) as client:
        remote = replay(env, paths, client=client, spec_text=changed, spec_name=str(sp), explain=1).to_json()
    assert _names(remote) == _names(local)
    want = []
    for p in paths:
        ctl = env.controller()
        for k, rec in enumerate(open_trace(p)):
            d = ctl.step(dict(rec["state"]), rec["request"])
            if d.behaviour != rec["behaviour"]:
                want.append((Path(p).name, k, rec["behaviour"], d.behaviour))
    got = [(Path(c["trace"]).name, c["tick"], c["recorded"], c["now"]) for c in local["changes"]]
    assert got == want and len(want) >= 10
    assert "why" in local["changes"][0]


def test_decide_at_a_parquet_tick_is_its_json_lines_twin(recorded, capsys):
    spec, (jl, pq) = next(x for x in recorded if x[1][0].endswith("crew_close.jsonl"))
    for at in ("0", "2", "3.05", "5.9"):
        outs = []
        for p in (jl, pq):
            rc, out, err = run_cli(capsys, "decide", spec, "--trace", p, "--at", at, "--json")
            assert rc == 0, err
            outs.append(json.loads(out))
        assert outs[0] == outs[1]
        assert outs[0]["behaviour"] == "stop"
    spec, (jl, pq) = next(x for x in recorded if x[1][0].endswith("forklift_clears.jsonl"))
    for at in ("1", "2.5", "3.3"):
        outs = [json.loads(run_cli(capsys, "decide", spec, "--trace", p, "--at", at, "--json")[1])
                for p in (jl, pq)]
        assert outs[0] == outs[1]
    assert outs[0]["behaviour"] == "slow" and outs[0]["memory"]["clock.started"] is True


def test_flat_member_keys_replay_as_member_lists(recorded, tmp_path):
    """A hand-written trace naming members by flat keys (`crew[0].x`): the same decisions,
    on the stepped path (construction, with memory) and the batch path (construction-crowd)."""
    for stem, coll in (("crew_close", "crew"), ("crowded_site", "workers")):
        spec, (jl, _) = next(x for x in recorded if x[1][0].endswith(f"{stem}.jsonl"))
        lines = Path(jl).read_text().splitlines()
        out = [lines[0]]
        for line in lines[1:]:
            rec = json.loads(line)
            for i, m in enumerate(rec["state"].pop(coll)):
                rec["state"].update({f"{coll}[{i}].{k}": v for k, v in m.items() if k != "id"})
            out.append(json.dumps(rec))
        p = tmp_path / f"{stem}-flat.jsonl"
        p.write_text("\n".join(out) + "\n")
        r = replay(certexplain.load(spec), [str(p)]).to_json()
        assert r["changed"] == 0 and r["ignored_variables"] == [] and r["ticks"] == len(lines) - 1, stem
