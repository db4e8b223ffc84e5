"""Laser scans from ROS 1 / ROS 2 bags, read by the `rosbags` package (no ROS install):
`pip install elevnav[lidar]`."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

__all__ = ["LaserScan", "scan_topics", "read_scans", "labelled_scans"]

LASER_SCAN = "sensor_msgs/msg/LaserScan"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"


class LaserScan(NamedTuple):
    """One `sensor_msgs/LaserScan`: its topic, header stamp (s), frame and fields."""

    topic: str
    stamp: float
    frame: str
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float


def _reader(path: str | Path) -> Any:
    try:
        from rosbags.highlevel import AnyReader
    except ImportError as e:  # pragma: no cover - the extra is installed in CI
        raise ImportError(
            "reading bags needs the rosbags package: pip install elevnav[lidar]"
        ) from e
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such bag")
    try:
        reader = AnyReader([path])
        reader.open()
    except Exception as e:
        raise ValueError(f"{path}: not a readable ROS bag ({e})") from e
    return reader


def scan_topics(path: str | Path) -> list[str]:
    """The bag's LaserScan topics, sorted."""
    reader = _reader(path)
    try:
        return sorted({c.topic for c in reader.connections if c.msgtype == LASER_SCAN})
    finally:
        reader.close()


def _scan(topic: str, m: Any) -> LaserScan:
    return LaserScan(
        topic,
        m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
        m.header.frame_id,
        np.asarray(m.ranges, dtype=np.float64),
        float(m.angle_min),
        float(m.angle_increment),
        float(m.range_min),
        float(m.range_max),
    )


def read_scans(path: str | Path, topic: str | None = None) -> Iterator[LaserScan]:
    """The bag's scans on `topic` (None: its only LaserScan topic) in recorded order."""
    reader = _reader(path)
    try:
        topics = sorted({c.topic for c in reader.connections if c.msgtype == LASER_SCAN})
        if topic is None:
            if len(topics) != 1:
                raise ValueError(
                    f"{path} has {len(topics)} LaserScan topics {topics}: choose one with topic="
                )
            topic = topics[0]
        if topic not in topics:
            raise ValueError(f"{path} has no LaserScan topic {topic!r}; it has {topics}")
        conns = [c for c in reader.connections if c.topic == topic]
        for c, _, raw in reader.messages(connections=conns):
            yield _scan(topic, reader.deserialize(raw, c.msgtype))
    finally:
        reader.close()


def labelled_scans(path: str | Path) -> list[tuple[LaserScan, np.ndarray]]:
    """leg_tracker's labelled bags: each `/training_scan` with the (L, 2) leg positions of
    the `/leg_cluster_positions` recorded just before it (laser frame)."""
    reader = _reader(path)
    out: list[tuple[LaserScan, np.ndarray]] = []
    try:
        legs: np.ndarray | None = None
        for c, _, raw in reader.messages():
            if c.topic == "/leg_cluster_positions" and c.msgtype == POSE_ARRAY:
                m = reader.deserialize(raw, c.msgtype)
                legs = np.array([[p.position.x, p.position.y] for p in m.poses]).reshape(-1, 2)
            elif c.topic == "/training_scan" and c.msgtype == LASER_SCAN:
                if legs is None:
                    raise ValueError(f"{path}: a training scan came before its leg labels")
                out.append((_scan(c.topic, reader.deserialize(raw, c.msgtype)), legs))
                legs = None
    finally:
        reader.close()
    if not out:
        raise ValueError(f"{path}: no labelled scans (/training_scan with /leg_cluster_positions)")
    return out
