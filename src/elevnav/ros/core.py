"""What the ROS node does, free of ROS: checked inputs in, a command (or a stop and its cause)
out. `elevnav.ros.node` only turns messages into these calls and the results into messages.
A scan's people are found with the known cabin's returns removed (the walls and door frame,
placed by the door pose) and every leg-sized cluster inside the cabin taken for a leg, as
`elevnav.robot.senses` does in the simulator.

Inputs: odometry (pose x, y, yaw and velocity vx, vy, both in the odom/map frame the door pose
is given in) and people, either as the Navigator's (N, 5) rows or as laser scans (detected and
tracked here, the laser at `mount` on the robot). Every input is checked: a non-finite value,
an empty scan or a stamp older than the last one is refused (its cause returned); `decide`
stops the robot (zero velocity) with a cause while odometry or people are missing or older
than `stale` seconds, and decides again as soon as good input returns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from elevnav.perception.detector import PeopleDetector
from elevnav.perception.tracker import PeopleTracker
from elevnav.robot.frames import rotate
from elevnav.robot.navigator import Command, Navigator
from elevnav.robot.senses import from_laser, to_laser
from elevnav.world.geometry import cabin_outline, robot_walls

__all__ = ["NodeCore", "Stop", "VelocitySmoother", "MAX_PENDING"]

MAX_PENDING = 50
"""Scans held at most while odometry of their time has not come."""


@dataclass(frozen=True)
class Stop:
    """Zero velocity, and why."""

    cause: str


@dataclass
class VelocitySmoother:
    """Limits how fast the commanded (linear, angular) may change: `linear_accel` (m/s^2) and
    `angular_accel` (rad/s^2); 0 leaves that one free. Stops are not smoothed."""

    linear_accel: float = 0.0
    angular_accel: float = 0.0
    last: tuple[float, float] = (0.0, 0.0)
    stamp: float | None = None

    def __call__(self, linear: float, angular: float, stamp: float) -> tuple[float, float]:
        """The smoothed command at `stamp`."""
        dt = 0.0 if self.stamp is None else max(stamp - self.stamp, 0.0)
        out = []
        for want, was, limit in zip(
            (linear, angular), self.last, (self.linear_accel, self.angular_accel)
        ):
            if limit > 0 and self.stamp is not None:
                want = was + float(np.clip(want - was, -limit * dt, limit * dt))
            out.append(want)
        self.last, self.stamp = (out[0], out[1]), stamp
        return out[0], out[1]

    def reset(self) -> None:
        """Forget the last command (the robot stands)."""
        self.last, self.stamp = (0.0, 0.0), None


@dataclass
class NodeCore:
    """The node's state between messages (see the module's doc)."""

    navigator: Navigator
    stale: float = 0.5
    detector: PeopleDetector | None = None
    tracker: PeopleTracker | None = None
    mount: tuple[float, float, float] = (0.0, 0.0, 0.0)
    smoother: VelocitySmoother = field(default_factory=VelocitySmoother)
    odom: tuple[np.ndarray, np.ndarray, float] | None = None
    people: tuple[np.ndarray, float] | None = None
    done: bool = False
    poses: list[tuple[float, np.ndarray]] = field(default_factory=list)
    """Recent odometry (stamp, pose), to place a scan where the robot was at its stamp."""
    pending: list[tuple[np.ndarray, float, float, float]] = field(default_factory=list)
    """Scans newer than the latest odometry, placed when odometry catches up."""
    known_cabin: bool = True
    """Remove the returns of the cabin's walls and door frame (from the door pose) and take
    every leg-sized cluster inside the cabin for a leg."""

    def __post_init__(self) -> None:
        nav = self.navigator
        self.walls = nav.door.points_to_map(robot_walls(nav.cfg))
        self.cabin = nav.door.points_to_map(cabin_outline(nav.cfg))

    def reset(self) -> None:
        """A new entry: the Navigator's clock, the tracks and the smoother start again."""
        self.navigator.reset()
        if self.tracker is not None:
            self.tracker.reset()
        self.smoother.reset()
        self.people = None
        self.done = False
        self.pending = []
        self.odom, self.poses = None, []

    def pose_at(self, stamp: float) -> np.ndarray:
        """The robot's pose (x, y, yaw) at `stamp`, interpolated in the recent odometry (the
        oldest one before it)."""
        stamps = [t for t, _ in self.poses]
        k = int(np.searchsorted(stamps, stamp))
        if k == 0:
            return self.poses[0][1]
        if k == len(stamps):
            return self.poses[-1][1]
        (t0, p0), (t1, p1) = self.poses[k - 1], self.poses[k]
        w = (stamp - t0) / (t1 - t0) if t1 > t0 else 1.0
        turn = math.remainder(p1[2] - p0[2], 2 * math.pi)
        return np.array([*(p0[:2] + w * (p1[:2] - p0[:2])), p0[2] + w * turn])

    def on_odom(
        self, pose: tuple[float, float, float], velocity: tuple[float, float], stamp: float
    ) -> str | None:
        """Take odometry; returns why it was refused (None: taken)."""
        p, v = np.asarray(pose, dtype=np.float64), np.asarray(velocity, dtype=np.float64)
        if not (np.isfinite(p).all() and np.isfinite(v).all() and math.isfinite(stamp)):
            return f"odometry is not finite (pose {p.tolist()}, velocity {v.tolist()})"
        if self.odom is not None and stamp < self.odom[2]:
            return f"odometry stamp {stamp} is older than the last ({self.odom[2]})"
        self.odom = (p, v, float(stamp))
        self.poses = [*self.poses[-49:], (float(stamp), p)]
        ready = [scan for scan in self.pending if scan[3] <= stamp]
        self.pending = [scan for scan in self.pending if scan[3] > stamp]
        for ranges, angle_min, angle_increment, scan_stamp in ready:
            self._track(ranges, angle_min, angle_increment, scan_stamp)
        return None

    def on_people(self, people: np.ndarray, stamp: float) -> str | None:
        """Take tracked people (N, 5) x, y, vx, vy, radius in the odom frame."""
        P = np.asarray(people, dtype=np.float64)
        if P.size == 0:
            P = np.zeros((0, 5))
        if P.ndim != 2 or P.shape[1] != 5:
            return f"people must be (N, 5) x, y, vx, vy, radius, got shape {P.shape}"
        if not (np.isfinite(P).all() and math.isfinite(stamp)) or (P[:, 4] <= 0).any():
            return "people are not finite with radius > 0"
        if self.people is not None and stamp < self.people[1]:
            return f"people stamp {stamp} is older than the last ({self.people[1]})"
        self.people = (P, float(stamp))
        return None

    def on_scan(
        self, ranges: np.ndarray, angle_min: float, angle_increment: float, stamp: float
    ) -> str | None:
        """Take a laser scan: its people, detected and tracked in the odom frame, the laser
        at `mount` on the robot where odometry puts it at the scan's stamp (a scan newer than
        the latest odometry waits for it)."""
        assert self.detector is not None and self.tracker is not None
        r = np.asarray(ranges, dtype=np.float64)
        if r.ndim != 1 or r.size == 0:
            return "the scan is empty"
        if not (
            math.isfinite(angle_min)
            and math.isfinite(angle_increment)
            and angle_increment > 0
            and math.isfinite(stamp)
        ):
            return f"the scan's angles are bad (angle_min {angle_min}, increment {angle_increment})"
        if np.isnan(r).all():
            return "the scan holds no valid range"
        seen = ([self.people[1]] if self.people else []) + [t for *_, t in self.pending]
        if seen and stamp < max(seen):
            return f"scan stamp {stamp} is older than the last ({max(seen)})"
        if self.odom is None or stamp > self.odom[2]:
            if len(self.pending) >= MAX_PENDING:
                return f"{MAX_PENDING} scans wait for odometry newer than theirs: scan dropped"
            self.pending.append((r, float(angle_min), float(angle_increment), float(stamp)))
            return None
        self._track(r, angle_min, angle_increment, stamp)
        return None

    def _track(self, r: np.ndarray, angle_min: float, angle_increment: float, stamp: float) -> None:
        """Detect a scan's people and track them in the odom frame, the laser placed by the
        robot's pose at the scan's stamp."""
        assert self.detector is not None and self.tracker is not None
        x, y, yaw = self.pose_at(stamp)
        mx, my, myaw = self.mount
        laser = np.array([*(np.array([x, y]) + rotate(np.array([mx, my]), yaw)), yaw + myaw])
        walls, cabin = (
            (to_laser(self.walls, laser), to_laser(self.cabin, laser))
            if self.known_cabin
            else (None, None)
        )
        found = self.detector.detect(
            r, angle_min, angle_increment, walls=walls, cabin=cabin, scored=True
        )
        xy = from_laser(found[:, :2], laser)
        tracks = self.tracker.update(np.concatenate([xy, found[:, 2:]], 1), stamp)
        self.people = (tracks[:, 1:6], float(stamp))

    def decide(self, now: float) -> Command | Stop:
        """The command at time `now`, or a Stop naming what is missing or stale."""
        if self.odom is None:
            return Stop("no odometry yet")
        if now - self.odom[2] > self.stale:
            return Stop(f"odometry is stale ({now - self.odom[2]:.3f} s old > {self.stale} s)")
        if self.people is None:
            return Stop("no people yet (a scan or a people message)")
        if now - self.people[1] > self.stale:
            return Stop(f"people are stale ({now - self.people[1]:.3f} s old > {self.stale} s)")
        if self.done:
            return Stop("the entry has ended (reset for the next)")
        pose, velocity, stamp = self.odom
        cfg = self.navigator.cfg
        x, y = self.navigator.door.points_to_cabin(pose[:2])
        if not (abs(x) <= cfg.cabin_width and -2 * cfg.hall_depth <= y <= cfg.cabin_depth):
            return Stop(
                f"the robot stands at ({x:.2f}, {y:.2f}) from the door (right, in): not before "
                f"it nor in the cabin; is the door pose right?"
            )
        try:
            cmd = self.navigator.decide(tuple(pose), tuple(velocity), self.people[0], stamp)
        except ValueError as e:
            return Stop(f"the Navigator refused its inputs: {e}")
        if cmd.status != "entering":
            self.done = True
            return cmd
        linear, angular = self.smoother(cmd.linear, cmd.angular, stamp)
        return cmd._replace(linear=linear, angular=angular)
