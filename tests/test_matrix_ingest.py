"""The feature x command matrix, ingest: a ROS bag of the worker's pose, the visibility and the
worker's zone, ingested under each family without collections (a member list maps from no
topic yet, docs/fleet.md), its ticks' decisions checked against the reference controller
stepped over the ingested states; then replayed under the same spec."""
from __future__ import annotations

import json

import pytest

pytest.importorskip("rosbags")

from fleetbags import MS, point_stamped, scalar, store, write  # noqa: E402
from matrix import reference as R  # noqa: E402
from matrix.harness import cli  # noqa: E402

MAPPING = """[ingest]
rate = 8.0
max_age = 0.5

[ingest.map]
"human.x"        = { topic = "/worker/pose", field = "point.x" }
"human.y"        = { topic = "/worker/pose", field = "point.y" }
"env.visibility" = { topic = "/perception/visibility", field = "data" }
"human.zone"     = { topic = "/worker/zone", field = "data", max_age = 1.0 }

[ingest.constant]
"robot.x" = 0.0
"robot.y" = 0.0
"env.door_closed" = true
"""


def bag(tmp_path):
    ts = store()
    pose = [(k * 100 * MS, point_stamped(ts, 6.0 - 0.25 * k if k < 20 else 1.0 + 0.25 * (k - 20), 0.5)) for k in range(50)]
    pose = [p for p in pose if not 22 <= p[0] // (100 * MS) <= 28]           # a gap: stale pose
    vis = [(k * 125 * MS, scalar(ts, "std_msgs/msg/Float64", v))
           for k, v in enumerate([0.9] * 8 + [0.5] * 6 + [0.95] * 12 + [float("nan")] + [0.9] * 13)]
    zone = [(k * 500 * MS, scalar(ts, "std_msgs/msg/String", z))
            for k, z in enumerate(["aisle", "aisle", "dock", "aisle", "aisle", "cell", "aisle", "aisle", "aisle", "aisle"])]
    return write(tmp_path / "bag", "mcap", {
        "/worker/pose": ("geometry_msgs/msg/PointStamped", pose),
        "/perception/visibility": ("std_msgs/msg/Float64", vis),
        "/worker/zone": ("std_msgs/msg/String", zone),
    })


@pytest.mark.parametrize("name", ["plain", "uncertainty", "time"])
def test_ingest_decides_the_reference_run(name, tmp_path):
    f = R.FAMILY[name]
    m = tmp_path / "map.toml"
    m.write_text(MAPPING)
    out = tmp_path / "run.jsonl"
    _, report, _ = cli("ingest", f.spec, bag(tmp_path), "--map", m, "--trace", out, "--json")
    records = [json.loads(x) for x in out.read_text().splitlines()][1:]
    assert report["ticks"] == len(records) >= 38
    assert report["stale"].get("human.x", 0) == 3
    ref = R.run(f, [dict(r["state"], t=r["t"]) for r in records])
    assert [r["behaviour"] for r in records] == [d.behaviour for d in ref]
    assert [r["binding"] for r in records] == [d.binding for d in ref]
    assert len({d.behaviour for d in ref}) >= 3
    _, replayed, _ = cli("replay", f.spec, out, "--json")
    assert replayed["changed"] == 0
