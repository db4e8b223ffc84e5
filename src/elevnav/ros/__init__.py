"""ROS 1: a thin layer over `elevnav.robot.Navigator` (`elevnav ros`) and a simulator node
(`elevnav ros-sim`). rospy comes from Debian's packages (`apt-get install ros-core
python3-rospy python3-sensor-msgs python3-geometry-msgs python3-nav-msgs python3-std-msgs`),
which live in /usr/lib/python3/dist-packages: `import_rospy` adds that folder (after every
other) when rospy is not importable otherwise, so elevnav's own venv runs the nodes."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = [
    "import_rospy",
    "yaw_of",
    "quaternion_of",
    "free_port",
    "roscore",
    "DEBIAN_DIST_PACKAGES",
    "PACKAGE",
]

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


def free_port() -> int:
    """A TCP port free on the loopback interface now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def roscore(home: str | Path, timeout: float = 30.0) -> Iterator[dict[str, str]]:
    """A real roscore on a free loopback port with ROS_HOME `home`, for the block: yields the
    environment that reaches it; stopped by its own process group at the end."""
    port = free_port()
    env = dict(
        os.environ,
        ROS_HOME=str(home),
        ROS_IP="127.0.0.1",
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
    )
    core = subprocess.Popen(
        ["roscore", "-p", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.time() + timeout
        while True:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            if time.time() > deadline or core.poll() is not None:
                raise RuntimeError(f"roscore did not start on port {port} within {timeout} s")
            time.sleep(0.2)
        yield env
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(core.pid, signal.SIGTERM)
        core.wait(timeout=30)


def yaw_of(q: Any) -> float:
    """The yaw (rad) of a quaternion message (x, y, z, w) about z."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_of(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by `yaw` about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)
