"""MCAP traces answer exactly as their JSON Lines twins (records, ticks served at any time,
the CLI's decide / why / why-not / ask / replay) over the shipped scenarios, and carry
Foxglove's well-known schemas: each channel's schema is a valid JSON schema its messages
satisfy, and the scene and log messages build Foxglove's own message types."""
from __future__ import annotations

import json
import tomllib

import pytest

pytest.importorskip("mcap")
from mcap.reader import make_reader  # noqa: E402

from certexplain.envelope import load  # noqa: E402
from certexplain.fleet.mcap_trace import (DECISION, EXPLANATION, FRAME, PROFILE, SCENE,  # noqa: E402
                                          TICK)
from certexplain.trace import TraceWriter, open_trace  # noqa: E402
from certexplain.view.scene import scene  # noqa: E402

from conftest import ROOT  # noqa: E402
from fleetspec import run_cli  # noqa: E402

SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def spec_of(scenario):
    return (scenario.parent / tomllib.loads(scenario.read_text())["scenario"]["spec"]).resolve()


@pytest.fixture(scope="module")
def twins(tmp_path_factory):
    """{scenario name: (spec, jsonl, mcap)}: each shipped scenario simulated into both formats."""
    import contextlib
    import io
    from certexplain.cli import main
    out = {}
    d = tmp_path_factory.mktemp("twins")
    for sc in SCENARIOS:
        spec = spec_of(sc)
        paths = []
        for suffix in (".jsonl", ".mcap"):
            p = d / f"{sc.stem}{suffix}"
            with contextlib.redirect_stdout(io.StringIO()):
                assert main(["simulate", str(spec), str(sc), "--trace", str(p)]) == 0
            paths.append(p)
        out[sc.stem] = (spec, *paths)
    return out


class Read:
    """What a plain MCAP reader sees in a file: header, summary, metadata, messages."""

    def __init__(self, path):
        with open(path, "rb") as f:
            r = make_reader(f, validate_crcs=True)
            self.header, self.summary = r.get_header(), r.get_summary()
            self.metadata = list(r.iter_metadata())
            self.messages = list(r.iter_messages(log_time_order=False))


def messages(path):
    r = Read(path)
    return r, r.messages


def times_of(recs):
    """Times to ask at: before the first tick, each decision change and just before it, the end."""
    ts = [recs[0]["t"] - 1.0, recs[-1]["t"] + 5.0]
    for a, b in zip(recs, recs[1:]):
        if a["behaviour"] != b["behaviour"]:
            ts += [b["t"], (a["t"] + b["t"]) / 2]
    return ts


@pytest.mark.parametrize("name", [s.stem for s in SCENARIOS])
def test_an_mcap_trace_serves_what_its_json_lines_twin_serves(twins, name):
    spec, jl, mc = twins[name]
    env = load(spec)
    a, b = open_trace(jl, env), open_trace(mc, env)
    assert a.header == b.header
    recs = a.records()
    assert b.records() == recs and len(recs) > 50
    assert len({r["behaviour"] for r in recs}) > 1
    for t in times_of(recs):
        assert b.at(t) == a.at(t), t
    assert b.first() == a.first() and b.last() == a.last()
    for beh in env.spec.behaviours:
        assert b.latest_with(beh, recs[-1]["t"]) == a.latest_with(beh, recs[-1]["t"])
    assert a.notes == b.notes == []


def _cli(capsys, *args):
    rc, out, err = run_cli(capsys, *args)
    assert rc == 0, err
    return out


def _same(capsys, cmd, spec, jl, mc, *rest):
    """The command's exit code, output and errors for both twins (the trace's name aside)."""
    a = run_cli(capsys, *cmd, spec, "--trace", jl, *rest)
    b = run_cli(capsys, *cmd, spec, "--trace", mc, *rest)
    assert (b[0], b[1].replace(str(mc), str(jl)), b[2].replace(str(mc), str(jl))) == a, (cmd, rest)
    return a


@pytest.mark.parametrize("name", ["palletizing_shift"])
def test_the_cli_answers_an_mcap_trace_as_its_twin(twins, capsys, name):
    spec, jl, mc = twins[name]
    recs = open_trace(jl).records()
    stop = next(r["t"] for r in recs if r["behaviour"] == "safe_stop")
    for t in (0.0, stop, recs[-1]["t"]):
        for cmd in (["decide"], ["why"], ["why-not", "--behaviour", "palletizing"]):
            assert _same(capsys, cmd, spec, jl, mc, "--at", t, "--json")[0] == 0
        for q in ("why did you stop?", "what are you doing?"):
            assert _same(capsys, ["ask"], spec, jl, mc, "--at", t, q)[0] == 0


@pytest.mark.slow
@pytest.mark.parametrize("name", [s.stem for s in SCENARIOS if s.stem != "palletizing_shift"])
def test_the_cli_answers_every_scenario_as_its_twin(twins, capsys, name):
    spec, jl, mc = twins[name]
    recs = open_trace(jl).records()
    for t in times_of(recs)[:6]:
        for cmd in (["decide"], ["why"]):
            _same(capsys, cmd, spec, jl, mc, "--at", t, "--json")
        _same(capsys, ["ask"], spec, jl, mc, "--at", t, "why?")


@pytest.mark.parametrize("name", [s.stem for s in SCENARIOS])
def test_replay_under_its_own_spec_changes_nothing(twins, capsys, name):
    spec, jl, mc = twins[name]
    j = json.loads(_cli(capsys, "replay", spec, mc, "--json"))
    k = json.loads(_cli(capsys, "replay", spec, jl, "--json"))
    assert j["changed"] == 0 and j["ticks"] == k["ticks"] == len(open_trace(jl).records())


def test_profile_metadata_and_channels(twins):
    spec, jl, mc = twins["palletizing_shift"]
    env = load(spec)
    r, msgs = messages(mc)
    assert r.header.profile == PROFILE
    [meta] = [m for m in r.metadata if m.name == "certexplain"]
    assert meta.metadata == {"format": "certexplain-trace/2", "envelope": env.id,
                             "version": env.version, "digest": env.digest}
    summary = r.summary
    topics = {c.topic: c for c in summary.channels.values()}
    assert set(topics) == {TICK, DECISION, SCENE, EXPLANATION}
    assert all(c.message_encoding == "json" and c.metadata.get("frame_id") == FRAME for c in topics.values())
    names = {t: summary.schemas[c.schema_id].name for t, c in topics.items()}
    assert names[SCENE] == "foxglove.SceneUpdate" and names[EXPLANATION] == "foxglove.Log"
    assert all(summary.schemas[c.schema_id].encoding == "jsonschema" for c in topics.values())
    # the tick channel's bodies are the JSON Lines trace's lines, byte for byte
    lines = jl.read_bytes().splitlines()[1:]
    ticks = [m.data for _, c, m in msgs if c.topic == TICK]
    assert ticks == lines


def test_every_message_satisfies_its_channels_json_schema(twins):
    jsonschema = pytest.importorskip("jsonschema")
    for name, (spec, jl, mc) in twins.items():
        _, msgs = messages(mc)
        checked = set()
        validators = {}
        for k, (s, c, m) in enumerate(msgs):
            if c.topic in checked and c.topic != EXPLANATION and k % 4:
                continue                                 # a sample of the many ticks and scenes
            if c.topic not in validators:
                schema = json.loads(s.data)
                jsonschema.Draft202012Validator.check_schema(schema)
                validators[c.topic] = jsonschema.Draft202012Validator(schema)
            validators[c.topic].validate(json.loads(m.data))
            checked.add(c.topic)
        assert {TICK, DECISION, EXPLANATION} <= checked, name


def _foxglove(value, schema, fx):
    """A JSON message as Foxglove's own message type (foxglove-sdk), by the schema's titles:
    a field name Foxglove's type lacks is a TypeError."""
    title = schema.get("title", "")
    if title == "time":
        return fx.Timestamp(sec=value["sec"], nsec=value["nsec"])
    if title == "duration":
        return fx.Duration(sec=value["sec"], nsec=value["nsec"])
    if "oneOf" in schema and title.startswith("foxglove."):
        enum = {"foxglove.LineType": "LinePrimitiveLineType"}.get(title, title.split(".", 1)[1])
        [word] = [o["title"] for o in schema["oneOf"] if o["const"] == value]
        return getattr(getattr(fx, enum), "".join(w.capitalize() for w in word.split("_")))
    if schema.get("type") == "array":
        return [_foxglove(v, schema["items"], fx) for v in value]
    if schema.get("type") == "object" and title.startswith("foxglove."):
        props = schema["properties"]
        assert set(value) <= set(props), set(value) - set(props)
        return getattr(fx, title.split(".", 1)[1])(**{k: _foxglove(v, props[k], fx) for k, v in value.items()})
    return value


def test_scene_and_log_messages_are_foxglove_messages(twins):
    fx = pytest.importorskip("foxglove.messages")
    for name in ("crowded_site", "palletizing_shift"):
        spec, jl, mc = twins[name]
        _, msgs = messages(mc)
        seen = set()
        for s, c, m in msgs:
            if c.topic in (SCENE, EXPLANATION) and c.topic not in seen or m.sequence % 97 == 0:
                if c.topic in (SCENE, EXPLANATION):
                    built = _foxglove(json.loads(m.data), json.loads(s.data), fx)
                    assert type(built).__name__ == {SCENE: "SceneUpdate", EXPLANATION: "Log"}[c.topic]
                    assert built.encode()
                    seen.add(c.topic)
        assert seen == {SCENE, EXPLANATION}


def test_the_scene_is_the_view_model_of_each_tick(twins):
    spec, jl, mc = twins["crowded_site"]
    env = load(spec)
    recs = open_trace(jl, env).records()
    _, msgs = messages(mc)
    scenes = [json.loads(m.data) for _, c, m in msgs if c.topic == SCENE]
    assert len(scenes) == len(recs)
    members = 0
    for rec, upd in list(zip(recs, scenes))[::25]:
        want = scene(env, open_trace(jl, env).at(rec["t"]))
        assert [e["id"] for e in upd["entities"]] == want.names()
        for e, w in zip(upd["entities"], want.entities):
            assert e["frame_id"] == FRAME
            assert e["texts"][0]["text"] == w.label
            if "spheres" in e:
                p = e["spheres"][0]["pose"]["position"]
                assert (p["x"], p["y"]) == (w.x, w.y)
            else:
                assert w.kind == "zone"
        members += sum(1 for w in want.entities if w.kind == "member")
        assert "robot" in want.names()
    assert members > 0


def test_an_explanation_at_each_decision_change(twins, capsys):
    spec, jl, mc = twins["forklift_occlusion"]
    recs = open_trace(jl).records()
    changes = [b["t"] for a, b in zip([None] + recs, recs) if a is None or a["behaviour"] != b["behaviour"]]
    _, msgs = messages(mc)
    logs = [(m.log_time, json.loads(m.data)) for _, c, m in msgs if c.topic == EXPLANATION]
    assert [ns for ns, _ in logs] == [round(t * 1e9) for t in changes]
    assert len(changes) > 1
    for t, (_, log) in zip(changes, logs):
        why = json.loads(_cli(capsys, "why", spec, "--trace", jl, "--at", t, "--json"))
        assert log["level"] == 2 and log["message"].startswith(why["text"].split(" Proved:")[0][:60])
        assert log["timestamp"] == {"sec": round(t * 1e9) // 10**9, "nsec": round(t * 1e9) % 10**9}


def test_appending_keeps_the_trace_and_adds_ticks(tmp_path):
    env = load(ROOT / "specs" / "palletizing.toml")
    sc = ROOT / "scenarios" / "palletizing_shift.toml"
    from certexplain.dialogue.scenario import load_scenario
    scen = load_scenario(sc)
    states = [scen.state_at(t, env, {}) for t in list(scen.times())[:20]]
    for p in (tmp_path / "a.jsonl", tmp_path / "a.mcap"):
        for half in (range(10), range(10, 20)):
            with TraceWriter(p, env) as w:
                for k in half:
                    w.append(env.decide(states[k]), k * 0.5)
    assert open_trace(tmp_path / "a.mcap").records() == open_trace(tmp_path / "a.jsonl").records()
    assert len(open_trace(tmp_path / "a.mcap").records()) == 20


def test_ingest_writes_the_same_trace_in_mcap(tmp_path, capsys):
    pytest.importorskip("rosbags")
    from test_fleet_ingest import MAPPING, messages as bag_messages
    from fleetbags import write
    from conftest import CONSTRUCTION
    bag = write(tmp_path / "bag", "mcap", bag_messages(False))
    (tmp_path / "map.toml").write_text(MAPPING)
    for out in ("t.jsonl", "t.mcap"):
        rc, _, err = run_cli(capsys, "ingest", CONSTRUCTION, bag, "--map", tmp_path / "map.toml",
                             "--trace", tmp_path / out)
        assert rc == 0, err
    env = load(CONSTRUCTION)
    recs = open_trace(tmp_path / "t.jsonl", env).records()
    assert open_trace(tmp_path / "t.mcap", env).records() == recs and len(recs) == 60
    assert any(r["margins"].get("proximity") == "-Infinity" for r in recs)   # ±inf kept as JSON Lines has it


def test_view_shows_an_mcap_trace_as_its_twin(twins):
    from certexplain.view.model import View
    spec, jl, mc = twins["crowded_site"]
    env = load(spec)
    a, b = View(env, jl).overview(), View(env, mc).overview()
    assert json.dumps(b, sort_keys=True).replace(mc.name, jl.name) == json.dumps(a, sort_keys=True)


def test_replay_under_another_spec_finds_the_same_changes(twins, capsys):
    _, jl, mc = twins["forklift_occlusion"]
    _, other, _ = twins["forklift_clears"]
    v2 = ROOT / "specs" / "construction-v2.toml"
    a = json.loads(_cli(capsys, "replay", v2, jl, other, "--json"))
    b = json.loads(_cli(capsys, "replay", v2, mc, other, "--json"))
    assert a["changed"] > 0
    assert json.dumps(b, sort_keys=True).replace(mc.name, jl.name) == json.dumps(a, sort_keys=True)
