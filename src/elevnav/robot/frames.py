"""The map frame a robot knows and the cabin frame the policy decides in.

Frames and units follow ROS REP 103/105: metres (a model's world units), seconds, radians;
x forward, y left, yaw counter-clockwise. The door pose in `map` is the middle of the door
line with its yaw pointing into the cabin. The cabin frame (elevnav's world) has its origin
at that point and its +y axis along the door's yaw, so its +x axis points to the right of a
robot that faces into the cabin: yaw_cabin = yaw_map - (door_yaw - pi / 2).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["DoorPose", "rotate"]


class DoorPose(NamedTuple):
    """The door in the map frame: the middle of its line (x, y) and the yaw into the cabin."""

    x: float
    y: float
    yaw: float

    @staticmethod
    def of(value: object) -> DoorPose:
        """A door pose from (x, y, yaw), checked finite; an error names the bad input."""
        pose = _finite_vector("door", value, 3)
        return DoorPose(float(pose[0]), float(pose[1]), float(pose[2]))

    @property
    def rotation(self) -> float:
        """The angle from the cabin frame's axes to the map's: door_yaw - pi / 2."""
        return self.yaw - math.pi / 2

    def points_to_cabin(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) map points in the cabin frame."""
        return self.vectors_to_cabin(np.asarray(xy, dtype=np.float64) - (self.x, self.y))

    def vectors_to_cabin(self, v: np.ndarray) -> np.ndarray:
        """(..., 2) map vectors (velocities) in the cabin frame's axes."""
        return rotate(np.asarray(v, dtype=np.float64), -self.rotation)

    def points_to_map(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) cabin points in the map frame."""
        return self.vectors_to_map(xy) + (self.x, self.y)

    def vectors_to_map(self, v: np.ndarray) -> np.ndarray:
        """(..., 2) cabin vectors in the map frame's axes."""
        return rotate(np.asarray(v, dtype=np.float64), self.rotation)

    def yaw_to_cabin(self, yaw: float) -> float:
        """A map yaw as a cabin heading (not wrapped: the identity door keeps it bit for bit)."""
        return yaw - self.rotation

    def yaw_to_map(self, heading: float) -> float:
        """A cabin heading as a map yaw (not wrapped)."""
        return heading + self.rotation


def rotate(v: np.ndarray, angle: float) -> np.ndarray:
    """(..., 2) vectors turned counter-clockwise by `angle` (a copy, exact for angle 0)."""
    c, s = math.cos(angle), math.sin(angle)
    if (c, s) == (1.0, 0.0):
        return v.copy()
    out = np.empty_like(v)
    out[..., 0] = c * v[..., 0] - s * v[..., 1]
    out[..., 1] = s * v[..., 0] + c * v[..., 1]
    return out


def _finite_vector(name: str, value: object, size: int) -> np.ndarray:
    """`value` as a finite float vector of `size` numbers, or a ValueError naming `name`."""
    try:
        out = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {size} numbers, got {value!r}") from None
    if out.shape != (size,):
        raise ValueError(f"{name} must be {size} numbers, got shape {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite, got {out.tolist()}")
    return out
