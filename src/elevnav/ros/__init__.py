"""ROS 1: a thin layer over `elevnav.robot.Navigator` (`elevnav ros`) and a simulator node
(`elevnav ros-sim`). rospy comes from Debian's packages (`apt-get install ros-core
python3-rospy python3-sensor-msgs python3-geometry-msgs python3-nav-msgs python3-std-msgs`),
which live in /usr/lib/python3/dist-packages: `import_rospy` adds that folder (after every
other) when rospy is not importable otherwise, so elevnav's own venv runs the nodes."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

__all__ = ["import_rospy", "yaw_of", "quaternion_of", "DEBIAN_DIST_PACKAGES", "PACKAGE"]

DEBIAN_DIST_PACKAGES = Path("/usr/lib/python3/dist-packages")
PACKAGE = Path(__file__).with_name("package")
"""A ROS package folder (package.xml, launch/elevnav.launch, nodes/elevnav_node): put it on
ROS_PACKAGE_PATH and `roslaunch elevnav elevnav.launch model:=...` runs the node."""


def import_rospy() -> Any:
    """rospy, from this Python's path or Debian's dist-packages; a clear error otherwise."""
    try:
        import rospy
    except ImportError:
        if DEBIAN_DIST_PACKAGES.is_dir() and str(DEBIAN_DIST_PACKAGES) not in sys.path:
            sys.path.append(str(DEBIAN_DIST_PACKAGES))
        try:
            import rospy
        except ImportError as e:
            raise ImportError(
                "the ROS nodes need rospy: on Debian 12, apt-get install ros-core python3-rospy "
                "python3-sensor-msgs python3-geometry-msgs python3-nav-msgs python3-std-msgs"
            ) from e
    return rospy


def yaw_of(q: Any) -> float:
    """The yaw (rad) of a quaternion message (x, y, z, w) about z."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_of(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by `yaw` about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)
