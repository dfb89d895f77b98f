"""Small ROS bags for the fleet tests, written with rosbags' own writers."""
from __future__ import annotations

from pathlib import Path

import numpy as np

T0 = 1_700_000_000 * 10**9          # recording clock of the first message (ns)
MS = 1_000_000


def store(ros1: bool = False):
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def point_stamped(ts, x: float, y: float):
    T = ts.types
    header = (T["std_msgs/msg/Header"](0, T["builtin_interfaces/msg/Time"](0, 0), "map")
              if "seq" in dict(ts.fielddefs["std_msgs/msg/Header"][1])
              else T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](0, 0), "map"))
    return T["geometry_msgs/msg/PointStamped"](header, T["geometry_msgs/msg/Point"](x, y, 0.0))


def odometry(ts, x: float, speed: float):
    T = ts.types
    hdr = T["std_msgs/msg/Header"]
    stamp = T["builtin_interfaces/msg/Time"](0, 0)
    header = hdr(0, stamp, "odom") if "seq" in dict(ts.fielddefs["std_msgs/msg/Header"][1]) else hdr(stamp, "odom")
    v3 = T["geometry_msgs/msg/Vector3"]
    pose = T["geometry_msgs/msg/PoseWithCovariance"](
        T["geometry_msgs/msg/Pose"](T["geometry_msgs/msg/Point"](x, 0.0, 0.0),
                                    T["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0)), np.zeros(36))
    twist = T["geometry_msgs/msg/TwistWithCovariance"](
        T["geometry_msgs/msg/Twist"](v3(speed, 0.0, 0.0), v3(0.0, 0.0, 0.0)), np.zeros(36))
    return T["nav_msgs/msg/Odometry"](header, "base_link", pose, twist)


def scalar(ts, typename: str, value):
    return ts.types[typename](value)


def write(path: Path, kind: str, topics: dict) -> Path:
    """topics: {topic: (msgtype, [(ns after T0, message or raw bytes), ...])}.
    kind: 'mcap' or 'sqlite3' (ROS 2 directory bags) or 'ros1' (a .bag file)."""
    ros1 = kind == "ros1"
    ts = store(ros1)
    if ros1:
        from rosbags.rosbag1 import Writer
        path = Path(path).with_suffix(".bag")
        w = Writer(path)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        w = Writer(path, version=9, storage_plugin=plugin)
    with w:
        conns = {topic: w.add_connection(topic, msgtype, typestore=ts) for topic, (msgtype, _) in topics.items()}
        events = sorted(((t, topic, m) for topic, (_, msgs) in topics.items() for t, m in msgs),
                        key=lambda e: (e[0], e[1]))
        for t, topic, m in events:
            msgtype = topics[topic][0]
            if isinstance(m, bytes):
                raw = m
            else:
                raw = ts.serialize_ros1(m, msgtype) if ros1 else ts.serialize_cdr(m, msgtype)
            w.write(conns[topic], T0 + t, raw)
    return path
