"""`ingest`: bags written with rosbags (MCAP, sqlite3, ROS 1) become traces whose every tick
is what a brute-force sample-and-hold over the messages gives, decided by one controller;
mapping mistakes are exit 2 naming the mapping's line."""
from __future__ import annotations

import json

import pytest

pytest.importorskip("rosbags")

from certexplain.decision import margin_json  # noqa: E402
from certexplain.fleet.ingest import ingest  # noqa: E402
from certexplain.fleet.mapping import load_mapping  # noqa: E402
from certexplain.trace import open_trace  # noqa: E402

from conftest import CONSTRUCTION  # noqa: E402
from fleetbags import MS, odometry, point_stamped, scalar, store, write  # noqa: E402
from fleetspec import run_cli  # noqa: E402

MAPPING = """\
# the worker, the robot and perception
[ingest]
rate = 10.0        # ticks per second
max_age = 0.5      # seconds
[ingest.map]
"human.x" = { topic = "/worker/pose", field = "point.x" }
"human.y" = { topic = "/worker/pose", field = "point.y" }
"robot.x" = { topic = "/robot/odom", field = "pose.pose.position.x" }
"robot.speed" = { topic = "/robot/odom", field = "twist.twist.linear.x" }
"env.visibility" = { topic = "/perception/visibility", field = "data" }
"env.occluder" = { topic = "/perception/occluder", field = "data" }
"human.guiding" = { topic = "/worker/guiding", field = "data" }
[ingest.constant]
"robot.y" = 0.0
"robot.load" = 300.0
"env.occluder_zone" = "none"
"env.occluder_near" = "none"
"human.side" = "right"
"""
SOURCES = {"human.x": ("/worker/pose", lambda m: m.point.x), "human.y": ("/worker/pose", lambda m: m.point.y),
           "robot.x": ("/robot/odom", lambda m: m.pose.pose.position.x),
           "robot.speed": ("/robot/odom", lambda m: m.twist.twist.linear.x),
           "env.visibility": ("/perception/visibility", lambda m: m.data),
           "env.occluder": ("/perception/occluder", lambda m: m.data),
           "human.guiding": ("/worker/guiding", lambda m: m.data)}
CONSTANTS = {"robot.y": 0.0, "robot.load": 300.0, "env.occluder_zone": "none",
             "env.occluder_near": "none", "human.side": "right"}


def messages(ros1: bool) -> dict:
    """6 s of a worker walking in, a gap in the worker's pose, one truncated message, a
    visibility dip and an occluder reading outside the spec's values."""
    ts = store(ros1)
    pose = [(i * 100 * MS, point_stamped(ts, 3.0 - i * 0.04, 0.4)) for i in range(60) if not 20 <= i < 30]
    pose[30] = (pose[30][0], b"\x00\x01\x00\x00\x01")                    # truncated
    odom = [(5 * MS + i * 20 * MS, odometry(ts, i * 0.002, 0.25 if i < 150 else 0.0)) for i in range(300)]
    vis = [(i * 500 * MS, scalar(ts, "std_msgs/msg/Float64", 0.95 - 0.05 * i)) for i in range(12)]
    occ = [(0, scalar(ts, "std_msgs/msg/String", "none")),
           (3000 * MS, scalar(ts, "std_msgs/msg/String", "forklift")),
           (5000 * MS, scalar(ts, "std_msgs/msg/String", "truck"))]
    guide = [(i * 1000 * MS, scalar(ts, "std_msgs/msg/Bool", i >= 3)) for i in range(6)]
    return {"/worker/pose": ("geometry_msgs/msg/PointStamped", pose),
            "/robot/odom": ("nav_msgs/msg/Odometry", odom),
            "/perception/visibility": ("std_msgs/msg/Float64", vis),
            "/perception/occluder": ("std_msgs/msg/String", occ),
            "/worker/guiding": ("std_msgs/msg/Bool", guide),
            "/camera/unmapped": ("std_msgs/msg/String", [(7, scalar(ts, "std_msgs/msg/String", "x"))])}


def brute_force(env, topics: dict, rate=10.0, max_age=0.5, own=None):
    """Sample-and-hold by scanning every message at every tick (own: {var: max_age}), each
    tick stepped through one controller (the state carries its time for a spec with memory)."""
    own = own or {}
    ctl = env.controller()
    timed = getattr(env, "temporal", None) is not None
    last = max(t for _, msgs in topics.values() for t, _ in msgs)
    first = min(t for _, msgs in topics.values() for t, _ in msgs)
    out, k = [], 0
    while first + round(k * 1e9 / rate) <= last:
        tick = first + round(k * 1e9 / rate)
        state = dict(CONSTANTS)
        for var, (topic, get) in SOURCES.items():
            seen = [(t, m) for t, m in topics[topic][1] if t <= tick]
            if seen and tick - seen[-1][0] <= own.get(var, max_age) * 1e9 and not isinstance(seen[-1][1], bytes):
                state[var] = get(seen[-1][1])
        t = round(k / rate, 9)
        if timed:
            state["t"] = t
        out.append((t, state, ctl.step(state)))
        k += 1
    return out


@pytest.mark.parametrize("kind", ["mcap", "sqlite3", "ros1"])
def test_every_tick_is_the_brute_force_sample_and_hold(construction, tmp_path, kind):
    topics = messages(kind == "ros1")
    bag = write(tmp_path / "bag", kind, topics)
    (tmp_path / "map.toml").write_text(MAPPING)
    mapping = load_mapping(tmp_path / "map.toml", construction.spec)
    for out in ("t.jsonl", "t.parquet") if kind == "mcap" else ("t.jsonl",):
        r = ingest(construction, bag, mapping, tmp_path / out)
        recs = list(open_trace(tmp_path / out, construction))
        want = brute_force(construction, topics)
        assert r.ticks == len(recs) == len(want) == 60
        for rec, (t, state, d) in zip(recs, want):
            assert rec["t"] == t
            assert rec["state"] == state, t
            assert rec["behaviour"] == d.behaviour and rec["binding"] == list(d.binding)
            assert rec["margins"] == {c: margin_json(m) for c, m in d.margins.items()}
            assert {e.get("variable") for e in rec.get("input_errors", [])} == \
                   {e.get("variable") for e in d.input_errors}
        assert r.topics["/worker/pose"] == 50 and r.unreadable == {"/worker/pose": 1}
        assert "/camera/unmapped" not in r.topics
        # the pose gap runs 1.9 .. 3.0 s: stale from t = 2.5 (age 0.6 > 0.5) to 2.9, and the
        # truncated message at 4.0 s leaves t = 4.0 missing too (not held over from 3.9)
        assert r.stale["human.x"] == 5
        assert "human.x" not in recs[40]["state"] and recs[41]["state"]["human.x"] == pytest.approx(3.0 - 41 * 0.04)


def test_a_variable_may_have_its_own_max_age(construction, tmp_path):
    """Visibility comes at 2 Hz: never stale under the mapping's 0.5 s; under its own 0.1 s
    only the ticks at most 0.1 s after a message hold it (24 of 60)."""
    topics = messages(False)
    bag = write(tmp_path / "bag", "mcap", topics)
    text = MAPPING.replace('field = "data" }\n"env.occluder"', 'field = "data", max_age = 0.1 }\n"env.occluder"')
    assert text != MAPPING
    for k, (mapping_text, own, stale) in enumerate(((MAPPING, {}, 0), (text, {"env.visibility": 0.1}, 36))):
        (tmp_path / "map.toml").write_text(mapping_text)
        out = tmp_path / f"t{k}.jsonl"
        r = ingest(construction, bag, load_mapping(tmp_path / "map.toml", construction.spec), out)
        recs = list(open_trace(out))
        assert [x["state"] for x in recs] == [s for _, s, _ in brute_force(construction, topics, own=own)]
        assert r.stale["env.visibility"] == stale
    assert [e["problem"] for e in recs[2]["input_errors"] if e.get("variable") == "env.visibility"] == [
        "missing: stale, the last /perception/visibility message is 0.2 s old (max_age 0.1 s)"]


def test_missing_readings_are_recorded_with_why(construction, tmp_path):
    topics = messages(False)
    bag = write(tmp_path / "bag", "mcap", topics)
    (tmp_path / "map.toml").write_text(MAPPING)
    ingest(construction, bag, load_mapping(tmp_path / "map.toml", construction.spec), tmp_path / "t.jsonl")
    recs = list(open_trace(tmp_path / "t.jsonl", construction))
    problems = {t: {e["variable"]: e["problem"] for e in r.get("input_errors", []) if "variable" in e}
                for t, r in ((r["t"], r) for r in recs)}
    assert problems[0.0]["robot.x"] == "missing: no /robot/odom message yet"
    assert problems[2.5]["human.x"] == ("missing: stale, the last /worker/pose message is 0.6 s old "
                                        "(max_age 0.5 s)")
    assert problems[4.0]["human.x"] == "missing: the last /worker/pose message could not be read"
    assert problems[5.0]["env.occluder"].startswith("'truck' is not one of")
    stop = recs[25]                                            # no worker position: fail-safe
    assert stop["behaviour"] == "stop" and stop["margins"]["proximity"] == "-Infinity"




def test_cli_json(tmp_path, capsys):
    bag = write(tmp_path / "bag", "sqlite3", messages(False))
    (tmp_path / "map.toml").write_text(MAPPING)
    rc, out, err = run_cli(capsys, "ingest", CONSTRUCTION, bag, "--map", tmp_path / "map.toml",
                       "--trace", tmp_path / "t.parquet", "--json")
    assert rc == 0, err
    j = json.loads(out)
    assert {"ticks", "topics", "stale", "trace"} <= set(j)
    assert j["ticks"] == 60 and j["topics"]["/robot/odom"] == 300 and j["trace"].endswith("t.parquet")
    assert j["stale"]["human.x"] == 5 and j["stale"]["env.visibility"] == 0
    rc, out, err = run_cli(capsys, "ingest", CONSTRUCTION, bag, "--map", tmp_path / "map.toml",
                       "--trace", tmp_path / "t.parquet")
    assert rc == 2 and "exists already" in err


def _line(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


@pytest.mark.parametrize("old, new, needle, message", [
    ('topic = "/worker/pose", field = "point.x"', 'topic = "/worker/psoe", field = "point.x"',
     '"human.x"', "topic '/worker/psoe' is not in"),
    ('field = "point.y"', 'field = "point.yy"', '"human.y"', "has no field 'yy' (fields: x, y, z)"),
    ('field = "twist.twist.linear.x"', 'field = "twist.twist.linear"', '"robot.speed"',
     "is a geometry_msgs/msg/Vector3 message"),
    ('"env.occluder" = { topic = "/perception/occluder"', '"env.occluder" = { topic = "/perception/visibility"',
     '"env.occluder"', "'env.occluder' is enum and needs a string, but /perception/visibility data is float64"),
    ('"human.guiding" = { topic', '"human.guidng" = { topic', '"human.guidng"', "names no variable"),
    ('"robot.load" = 300.0', '"robot.load" = 9000.0', '"robot.load"', "is outside the range"),
    ('"human.side" = "right"', '"human.side" = "right"\n"human.x" = 1.0', '"human.x" = 1.0',
     "is both mapped"),
    ('field = "data" }\n"env.occluder"', 'field = "data", scale = 2 }\n"env.occluder"', '"env.visibility"',
     "unknown key 'scale'"),
    ('field = "pose.pose.position.x"', 'field = "pose..x"', '"robot.x"', "must be a field path"),
    ("max_age = 0.5      # seconds", "max_age = -1", "max_age", "must be a positive number"),
    ("max_age = 0.5      # seconds\n", "", "[ingest]", "needs max_age"),
    ('field = "data" }\n"env.occluder"', 'field = "data", max_age = 0 }\n"env.occluder"', '"env.visibility"',
     "max_age must be a positive number of seconds"),
])
def test_mapping_mistakes_name_the_line(tmp_path, capsys, old, new, needle, message):
    bag = write(tmp_path / "bag", "mcap", messages(False))
    text = MAPPING.replace(old, new)
    assert text != MAPPING
    (tmp_path / "map.toml").write_text(text)
    rc, out, err = run_cli(capsys, "ingest", CONSTRUCTION, bag, "--map", tmp_path / "map.toml", "--trace", tmp_path / "t.jsonl")
    assert rc == 2, (out, err)
    assert "Traceback" not in err
    assert f"map.toml:{_line(text, needle)}:" in err and message in err, err
    assert not (tmp_path / "t.jsonl").exists()


def _strip_definitions(bag):
    """Make a bag like those of older ROS 2 releases, which carry no message definitions."""
    import sqlite3
    db = sqlite3.connect(next(bag.glob("*.db3")))
    db.execute("DELETE FROM message_definitions")
    db.commit()
    db.close()


def test_bag_without_definitions_uses_the_standard_types(construction, tmp_path):
    topics = messages(False)
    bag = write(tmp_path / "bag", "sqlite3", topics)
    _strip_definitions(bag)
    (tmp_path / "map.toml").write_text(MAPPING)
    r = ingest(construction, bag, load_mapping(tmp_path / "map.toml", construction.spec), tmp_path / "t.jsonl")
    recs = list(open_trace(tmp_path / "t.jsonl", construction))
    assert r.ticks == 60 and [x["state"] for x in recs] == [s for _, s, _ in brute_force(construction, topics)]


def test_unknown_message_type(tmp_path, capsys):
    """A topic whose type the bag does not define (and ROS does not ship) is bad input."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_types_from_msg
    ts = store()
    ts.register(get_types_from_msg("float64 x", "my_msgs/msg/Secret"))
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection("/worker/pose", "my_msgs/msg/Secret", typestore=ts)
        w.write(c, 1, ts.serialize_cdr(ts.types["my_msgs/msg/Secret"](1.0), "my_msgs/msg/Secret"))
    _strip_definitions(bag)
    text = MAPPING.split("[ingest.map]")[0] + '[ingest.map]\n"human.x" = { topic = "/worker/pose", field = "x" }\n'
    (tmp_path / "map.toml").write_text(text)
    rc, _, err = run_cli(capsys, "ingest", CONSTRUCTION, bag, "--map", tmp_path / "map.toml", "--trace", tmp_path / "t.jsonl")
    assert rc == 2 and "Traceback" not in err, err
    assert f"map.toml:{_line(text, 'human.x')}:" in err and "'my_msgs/msg/Secret', which the bag does not define" in err


def test_bad_bags(tmp_path, capsys):
    (tmp_path / "map.toml").write_text(MAPPING)
    rc, _, err = run_cli(capsys, "ingest", CONSTRUCTION, tmp_path / "none", "--map", tmp_path / "map.toml", "--trace", tmp_path / "t.jsonl")
    assert rc == 2 and "no such bag" in err
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag at all")
    rc, _, err = run_cli(capsys, "ingest", CONSTRUCTION, junk, "--map", tmp_path / "map.toml", "--trace", tmp_path / "t.jsonl")
    assert rc == 2 and "cannot read the bag" in err and "Traceback" not in err
    (tmp_path / "bad.toml").write_text("[ingest\nrate = 1")
    rc, _, err = run_cli(capsys, "ingest", CONSTRUCTION, junk, "--map", tmp_path / "bad.toml", "--trace", tmp_path / "t.jsonl")
    assert rc == 2 and "bad.toml:1:" in err and "TOML syntax" in err
