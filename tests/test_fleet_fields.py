"""Compiled field readers agree with rosbags' full deserializer on every leaf of random
messages: CDR in both byte orders and ROS 1, standard and deliberately misaligned types."""
from __future__ import annotations

import random

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.interfaces import Nodetype  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from certexplain.fleet.fields import FieldError, compile_reader, leaf_type  # noqa: E402

INNER = """
uint8 tag
float64 value
string name
"""
TRICKY = """
uint8 a
string name
float64[] seq_d
int16 b
float64 c
bool flag
uint8[] raw
float64 after_raw
certexplain_test/Inner[] inners
float32 f
string[] words
int64 big
geometry_msgs/Point[2] corners
uint32[3] counts
certexplain_test/Inner one
char letter
byte signed
float64 tail
"""


@pytest.fixture(scope="module")
def ts():
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(INNER, "certexplain_test/msg/Inner"))
    store.register(get_types_from_msg(TRICKY, "certexplain_test/msg/Tricky"))
    return store


INT_RANGES = {"int8": (-128, 127), "uint8": (0, 255), "int16": (-2**15, 2**15 - 1),
              "uint16": (0, 2**16 - 1), "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
              "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1), "byte": (-128, 127), "char": (0, 255)}


def _base(rng, name):
    if name in INT_RANGES:
        return rng.randint(*INT_RANGES[name])
    if name == "bool":
        return rng.random() < 0.5
    if name == "string":
        return "".join(rng.choice("abcxyz_") for _ in range(rng.randint(0, 9)))
    if name == "float32":
        return float(np.float32(rng.uniform(-1e3, 1e3)))
    return rng.uniform(-1e6, 1e6)


def _np(name):
    return {"bool": np.bool_, "char": np.uint8, "byte": np.int8}.get(name, getattr(np, name, None))


def make(ts, rng, typename):
    values = []
    for _, desc in ts.get_msgdef(typename).fields:
        values.append(_value(ts, rng, desc))
    return ts.types[typename](*values)


def _value(ts, rng, desc):
    kind, what = desc
    if kind == Nodetype.BASE:
        return _base(rng, what[0])
    if kind == Nodetype.NAME:
        return make(ts, rng, what)
    sub, n = what
    count = n if kind == Nodetype.ARRAY else rng.randint(0, 3)
    items = [_value(ts, rng, sub) for _ in range(count)]
    if sub[0] == Nodetype.BASE and sub[1][0] != "string":
        return np.array(items, dtype=_np(sub[1][0]))
    return items


def leaves(ts, typename, prefix=""):
    """Every leaf path, with indices 0..3 into arrays and sequences."""
    for name, desc in ts.get_msgdef(typename).fields:
        yield from _leaves(ts, desc, prefix + name)


def _leaves(ts, desc, path):
    kind, what = desc
    if kind == Nodetype.BASE:
        yield path
    elif kind == Nodetype.NAME:
        yield from leaves(ts, what, path + ".")
    else:
        sub, n = what
        for i in range(n if kind == Nodetype.ARRAY else 4):
            yield from _leaves(ts, sub, f"{path}[{i}]")


def expected(msg, path):
    obj = msg
    for seg in path.split("."):
        name, _, idx = seg.partition("[")
        obj = getattr(obj, name)
        if idx:
            i = int(idx[:-1])
            if i >= len(obj):
                return None
            obj = obj[i]
    return obj.item() if isinstance(obj, np.generic) else obj


@pytest.mark.parametrize("typename", ["certexplain_test/msg/Tricky", "nav_msgs/msg/Odometry",
                                      "sensor_msgs/msg/LaserScan", "geometry_msgs/msg/PointStamped"])
def test_every_leaf_matches_rosbags(ts, typename):
    rng = random.Random(7)
    paths = list(leaves(ts, typename))
    cdr = compile_reader(ts, typename, paths)
    ros1 = compile_reader(ts, typename, paths, ros1=True)
    for _ in range(40):
        msg = make(ts, rng, typename)
        want = [expected(msg, p) for p in paths]
        for little in (True, False):
            raw = bytes(ts.serialize_cdr(msg, typename, little_endian=little))
            assert ts.deserialize_cdr(raw, typename) is not None
            assert list(cdr(raw)) == want
        assert list(ros1(bytes(ts.serialize_ros1(msg, typename)))) == want


def test_subsets_stop_early_and_agree(ts):
    """Readers of a few fields (which stop after the last one) agree with the full reader."""
    rng = random.Random(11)
    typename = "certexplain_test/msg/Tricky"
    paths = list(leaves(ts, typename))
    msgs = [make(ts, rng, typename) for _ in range(30)]
    raws = [bytes(ts.serialize_cdr(m, typename)) for m in msgs]
    for _ in range(60):
        some = rng.sample(paths, rng.randint(1, 4))
        read = compile_reader(ts, typename, some)
        for m, raw in zip(msgs, raws):
            assert list(read(raw)) == [expected(m, p) for p in some]


def test_same_field_twice(ts):
    read = compile_reader(ts, "geometry_msgs/msg/PointStamped", ["point.x", "point.x", "header.frame_id"])
    msg = make(ts, random.Random(1), "geometry_msgs/msg/PointStamped")
    x, x2, frame = read(bytes(ts.serialize_cdr(msg, "geometry_msgs/msg/PointStamped")))
    assert x == x2 == msg.point.x and frame == msg.header.frame_id


@pytest.mark.parametrize("path, message", [
    ("point.w", "has no field 'w' (fields: x, y, z)"),
    ("pointt", "has no field 'pointt'"),
    ("point", "is a geometry_msgs/msg/Point message, not a number, bool or string: name one of its fields (x, y, z)"),
    ("point.x.y", "is float64; it has no field 'y'"),
    ("point[0]", "not an array"),
    ("header.frame_id[2]", "not an array"),
])
def test_bad_paths_say_what_is_wrong(ts, path, message):
    with pytest.raises(FieldError, match=None) as e:
        leaf_type(ts, "geometry_msgs/msg/PointStamped", path)
    assert message in str(e.value)


def test_array_paths(ts):
    assert leaf_type(ts, "nav_msgs/msg/Odometry", "pose.covariance[35]") == "float64"
    with pytest.raises(FieldError, match="beyond the array's 36 elements"):
        leaf_type(ts, "nav_msgs/msg/Odometry", "pose.covariance[36]")
    with pytest.raises(FieldError, match=r"name one element, as pose.covariance\[0\]"):
        leaf_type(ts, "nav_msgs/msg/Odometry", "pose.covariance")
    with pytest.raises(FieldError, match="no definition"):
        leaf_type(ts, "my_msgs/msg/Nope", "x")


def test_truncated_message_raises_not_garbage(ts):
    import struct
    read = compile_reader(ts, "nav_msgs/msg/Odometry", ["twist.twist.linear.x"])
    msg = make(ts, random.Random(3), "nav_msgs/msg/Odometry")
    raw = bytes(ts.serialize_cdr(msg, "nav_msgs/msg/Odometry"))
    with pytest.raises((struct.error, ValueError)):
        read(raw[:40])
    with pytest.raises(ValueError):
        read(b"\x07\x07" + raw[2:])                  # not a CDR encapsulation
