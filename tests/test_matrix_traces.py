"""The feature x command matrix, traces: simulate, replay, ask and plot on each family of
tests/matrix/, with a scenario per family (tests/matrix/scenario.py). The trace's recorded
decisions are the hand-written reference controller's, stepped over the recorded states."""
from __future__ import annotations

import json
import re
from fractions import Fraction

import pytest

from matrix import gen
from matrix import reference as R
from matrix.harness import cli, envelope, write_state
from matrix.scenario import scenario_toml

FAMILIES = R.FAMILIES


def fam(name: str) -> R.Family:
    return R.FAMILY[name]


@pytest.fixture(scope="module")
def traces(tmp_path_factory):
    """simulate of every family's scenario, once: {family: (simulate's JSON, trace path, records)}."""
    out = {}
    for name in FAMILIES:
        d = tmp_path_factory.mktemp(f"trace-{name}")
        scn = d / "scenario.toml"
        scn.write_text(scenario_toml(fam(name)))
        trace = d / "run.jsonl"
        _, sim, _ = cli("simulate", fam(name).spec, scn, "--trace", trace, "--json")
        lines = [json.loads(x) for x in trace.read_text().splitlines()]
        out[name] = (sim, trace, [r for r in lines if "state" in r])
    return out


@pytest.mark.parametrize("name", FAMILIES)
def test_simulate_records_the_reference_run(name, traces):
    sim, _, records = traces[name]
    assert sim["ticks"] == len(records) == 57
    ref = R.run(fam(name), [dict(r["state"], t=r["t"]) for r in records], [r["request"] for r in records])
    for r, d in zip(records, ref):
        assert (r["behaviour"], r["binding"], r["active"]) == (d.behaviour, d.binding, d.active), (r["t"], r["state"], d.status)
    assert len(set(d.behaviour for d in ref)) >= 3
    counts = {}
    for d in ref:
        counts[d.behaviour] = counts.get(d.behaviour, 0) + 1
    assert sim["decisions"] == counts




@pytest.mark.parametrize("name", FAMILIES)
def test_replay_under_the_same_spec_changes_nothing(name, traces):
    _, trace, records = traces[name]
    _, out, _ = cli("replay", fam(name).spec, trace, "--json")
    assert out["ticks"] == len(records)
    assert out["ignored_variables"] == []
    assert out["changed"] == 0, out["changes"][:3]


@pytest.mark.parametrize("name", FAMILIES)
def test_replay_under_a_changed_spec_lists_the_reference_changes(name, traces, tmp_path, monkeypatch):
    """Replayed under the spec with v_min = 0.85 (a changed envelope), the ticks that change
    are the ones the reference, re-decided with that threshold, decides differently."""
    _, trace, records = traces[name]
    spec = tmp_path / "changed.toml"
    text = re.sub(r"(v_min +)= \{ value = 0\.6,", r"\1= { value = 0.85,", fam(name).spec.read_text())
    assert "value = 0.85," in text
    spec.write_text(text)
    _, out, _ = cli("replay", spec, trace, "--json")
    monkeypatch.setattr(R, "V_MIN", Fraction(0.85))
    now = [d.behaviour for d in R.run(fam(name), [dict(r["state"], t=r["t"]) for r in records],
                                      [r["request"] for r in records])]
    expected = [(r["t"], r["behaviour"], b) for r, b in zip(records, now) if b != r["behaviour"]]
    assert expected
    assert [(c["t"], c["recorded"], c["now"]) for c in out["changes"]] == expected


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                       dashboard_address=None)
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


@pytest.mark.parametrize("name", FAMILIES)
def test_parquet_trace_and_dask_replay(name, traces, tmp_path, dask_client):
    """The scenario simulated to a Parquet trace records the reference's run too, and its
    replay under the same spec, locally and on a Dask cluster, changes nothing."""
    from certexplain.fleet.replay import replay
    from certexplain.trace import open_trace

    f = fam(name)
    scn = tmp_path / "scenario.toml"
    scn.write_text(scenario_toml(f))
    trace = tmp_path / "run.parquet"
    cli("simulate", f.spec, scn, "--trace", trace, "--json")
    records = [r for r in open_trace(trace) if "state" in r]
    assert [r["behaviour"] for r in records] == [r["behaviour"] for r in traces[name][2]]
    env = envelope(name)
    local = replay(env, [str(trace)]).to_json()
    remote = replay(env, [str(trace)], client=dask_client, spec_text=f.spec.read_text()).to_json()
    assert remote["changed"] == local["changed"] and remote["changes"] == local["changes"]
    assert local["changed"] == 0, local["changes"][:3]


@pytest.mark.parametrize("name", ["time", "all"])
def test_decide_a_tick_with_its_memory(name, traces, tmp_path):
    """A state file carrying a trace record's memory judges that tick of the run
    (docs/time.md): each decision is the reference's at that tick, continue included."""
    _, _, records = traces[name]
    ref = R.run(fam(name), [dict(r["state"], t=r["t"]) for r in records])
    picked = [i for i, d in enumerate(ref) if d.behaviour == "continue"][:3] + [i for i, d in enumerate(ref) if d.behaviour == "slow"][1:3]
    assert len(picked) == 5
    for i in picked:
        state = dict(records[i]["state"], t=records[i]["t"], memory=records[i]["memory"])
        _, out, _ = cli("decide", fam(name).spec, "--state", write_state(tmp_path / "s.json", state), "--json")
        assert (out["behaviour"], out["binding"]) == (ref[i].behaviour, ref[i].binding), (i, records[i]["t"])


# ---------------------------------------------------------------- ask

WHY = {"slow": "why did you slow down?", "stop": "why did you stop?", "pause": "why did you pause?"}


@pytest.mark.parametrize("name", FAMILIES)
def test_ask_why_on_a_state(name, tmp_path):
    f = fam(name)
    asked = 0
    for s in gen.states(f, 41, 60, bad=0.0, boxes=name != "all"):
        r = R.decide(f, s)
        if r.behaviour == "continue" or asked >= 3:
            continue
        _, out, _ = cli("ask", f.spec, "--state", write_state(tmp_path / "s.json", s), WHY[r.behaviour], "--json")
        assert out["intent"] == "why" and out["behaviour"] == r.behaviour, out
        assert out["grounding"]["constraints"] == r.binding, (s, out)
        asked += 1
    assert asked == 3


@pytest.mark.parametrize("name", FAMILIES)
def test_ask_why_on_a_trace(name, traces):
    _, trace, records = traces[name]
    ref = R.run(fam(name), [dict(r["state"], t=r["t"]) for r in records])
    tick = next(i for i, d in enumerate(ref) if d.behaviour == "stop" and i > 0)
    _, out, _ = cli("ask", fam(name).spec, "--trace", trace, "--at", records[tick]["t"], "why did you stop?", "--json")
    assert out["behaviour"] == "stop" and out["t"] == records[tick]["t"], out
    assert out["grounding"]["constraints"] == ref[tick].binding, out


@pytest.mark.parametrize("name", FAMILIES)
def test_chat_on_a_trace(name, traces):
    """chat --json over the trace: each question one JSON line; `:at T` moves to the tick, and
    the why there is grounded on the reference's binding constraints."""
    _, trace, records = traces[name]
    ref = R.run(fam(name), [dict(r["state"], t=r["t"]) for r in records])
    stop = next(i for i, d in enumerate(ref) if d.behaviour == "stop" and i > 0)
    slow = next(i for i, d in enumerate(ref) if d.behaviour == "slow" and d.binding)
    lines = [f":at {records[stop]['t']}", "why did you stop?", f":at {records[slow]['t']}", "why did you slow down?"]
    _, text, _ = cli("chat", fam(name).spec, "--trace", trace, "--json", process=True, stdin="\n".join(lines) + "\n")
    turns = [json.loads(x) for x in text.splitlines() if x.strip()]
    answers = [t for t in turns if "said" in t]
    assert [a["behaviour"] for a in answers] == ["stop", "slow"], turns
    assert [a["grounding"]["constraints"] for a in answers] == [ref[stop].binding, ref[slow].binding], turns


@pytest.mark.parametrize("name", FAMILIES)
def test_plot(name, traces, tmp_path):
    _, trace, _ = traces[name]
    png = tmp_path / "run.png"
    _, out, _ = cli("plot", trace, "--out", png, "--spec", fam(name).spec, "--json")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out["out"] == str(png)
