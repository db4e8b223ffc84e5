"""What a robot senses of the simulator's people, so a Navigator decides on the people it
would see, not the simulator's: its lidar (each step's scan -> `PeopleDetector` ->
`PeopleTracker`: `LidarSenses`) or a tracker's output as noise (`NoisySenses`).

The laser sits on the robot (`LidarConfig.mount`); the detector removes the known cabin's
returns (walls and door frame, from the door pose) and takes every leg-sized cluster inside
it for a leg; detections go to the map frame by the robot's pose (odometry: exact here) and
are tracked there; the confirmed tracks are the Navigator's `people`.
"""

from __future__ import annotations

import numpy as np

from elevnav.perception.detector import PeopleDetector, detector_preset
from elevnav.perception.tracker import PeopleTracker, scan_tracker
from elevnav.robot.frames import DoorPose, rotate
from elevnav.world.config import WorldConfig, units_per_metre
from elevnav.world.dynamics import WorldState
from elevnav.world.geometry import cabin_outline, robot_walls
from elevnav.world.lidar import LidarConfig, Scan, lidar_for, scan_scenes, sensor_scale

__all__ = [
    "LidarSenses",
    "NoisySenses",
    "NOISE",
    "to_laser",
    "from_laser",
    "watch_stamps",
    "WATCH",
    "SCAN_PERIOD",
]

WATCH = 0.5
"""Seconds the robot watches the open door before its first decision."""
SCAN_PERIOD = 0.1
"""The lidar's scan period while it watches (10 Hz)."""


def watch_stamps(stamp: float, watch: float = WATCH) -> list[float]:
    """The stamps of the scans taken while watching before a first decision at `stamp`."""
    return [stamp - SCAN_PERIOD * k for k in range(int(round(watch / SCAN_PERIOD)), 0, -1)]


def to_laser(xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(..., 2) points given in the frame the laser's pose (x, y, yaw) is in, in the laser's."""
    return rotate(np.asarray(xy, dtype=np.float64) - pose[:2], -float(pose[2]))


def from_laser(xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(..., 2) laser-frame points in the frame the laser's pose (x, y, yaw) is in."""
    return rotate(np.asarray(xy, dtype=np.float64), float(pose[2])) + pose[:2]


class LidarSenses:
    """One robot's lidar, detector and tracker in scenes of `cfg` (the presets of its units
    unless given); `people` returns the tracked people in the map frame of `door`. Before
    an episode's first decision the robot watches the open door for `watch` seconds (scans
    at 10 Hz of the scene as it starts), so people standing still are tracked when it sets
    off, as a robot waiting at the landing would have them. With `trust_cabin` every
    leg-sized cluster inside the cabin is a leg (`PeopleDetector.detect`'s `cabin`); without
    it the detector's classifier judges those too."""

    def __init__(
        self,
        cfg: WorldConfig,
        door: DoorPose,
        lidar: LidarConfig | None = None,
        detector: PeopleDetector | None = None,
        tracker: PeopleTracker | None = None,
        watch: float = WATCH,
        trust_cabin: bool = True,
    ):
        scale = sensor_scale(cfg)
        self.cfg, self.door = cfg, door
        self.lidar = lidar or lidar_for(cfg)
        self.detector = detector or PeopleDetector(detector_preset(scale))
        self.tracker = tracker or PeopleTracker(scan_tracker(scale))
        self.walls = robot_walls(cfg)
        self.cabin = cabin_outline(cfg) if trust_cabin else None
        self.watch = watch
        self.reset(None)

    def reset(self, rng: np.random.Generator | None) -> None:
        """A new episode: no tracks; noise and dropouts from `rng` (None: noise-free)."""
        self.tracker.reset()
        self.rng = rng
        self.last: Scan | None = None
        self.detections = np.zeros((0, 4))

    def people(self, state: WorldState, b: int, stamp: float) -> np.ndarray:
        """(M, 5) x, y, vx, vy, radius in map: the confirmed tracks after scanning scene `b`."""
        if self.tracker.stamp is None:
            for earlier in watch_stamps(stamp, self.watch):
                self._scan(state, b, earlier)
        return self._scan(state, b, stamp)

    def _scan(self, state: WorldState, b: int, stamp: float) -> np.ndarray:
        m = state.mask[b]
        scan = scan_scenes(
            self.lidar,
            self.cfg,
            state.robot_pos[b : b + 1],
            state.robot_heading[b : b + 1],
            state.human_pos[b : b + 1],
            state.human_vel[b : b + 1],
            state.human_radius[b : b + 1],
            m[None],
            self.rng,
        )
        self.last = scan
        pose = scan.pose[0]
        found = self.detector.detect(
            scan.ranges[0],
            self.lidar.angle_min,
            self.lidar.angle_increment,
            walls=to_laser(self.walls, pose),
            cabin=None if self.cabin is None else to_laser(self.cabin, pose),
            scored=True,
        )
        cabin = from_laser(found[:, :2], pose)
        self.detections = np.concatenate([self.door.points_to_map(cabin), found[:, 2:]], 1)
        tracks = self.tracker.update(self.detections, stamp)
        return tracks[:, 1:6]

    def seen(self, slots: int) -> np.ndarray:
        """(slots,) how many beams of the last scan hit each person slot."""
        assert self.last is not None
        hit = self.last.hit[0]
        return np.bincount(hit[hit >= 0], minlength=slots)


NOISE = 0.05
"""`NoisySenses`' standard deviation of a position, in metres."""


class NoisySenses:
    """People seen with Gaussian noise of `sigma` metres (scaled to `cfg`'s units) on each
    position, per axis. Without a tracker, as a sensor that knows who is who but not exactly
    where: each velocity is the difference of the last two noisy positions over the step
    (the first step's from a noisy look one step before, when the robot watched them
    standing). With `tracker` (a `PeopleTracker`), as a robot would run one: the noisy
    positions are its detections, watched for `watch` s at 10 Hz before the first decision
    like the lidar's, and its confirmed tracks are the people. The noise is drawn from each
    episode's generator (None: none)."""

    def __init__(
        self,
        cfg: WorldConfig,
        door: DoorPose,
        sigma: float = NOISE,
        tracker: PeopleTracker | None = None,
        watch: float = WATCH,
    ):
        if not (np.isfinite(sigma) and sigma >= 0):
            raise ValueError(f"sigma must be finite and >= 0 (metres), got {sigma!r}")
        self.cfg, self.door = cfg, door
        self.sigma = sigma * units_per_metre(cfg)
        self.tracker, self.watch = tracker, watch
        self.reset(None)

    def reset(self, rng: np.random.Generator | None) -> None:
        """A new episode: nothing seen yet; noise from `rng`."""
        self.rng = rng
        self.previous: np.ndarray | None = None
        if self.tracker is not None:
            self.tracker.reset()

    def _tracked(
        self, tracker: PeopleTracker, state: WorldState, b: int, stamp: float
    ) -> np.ndarray:
        m = state.mask[b]
        first = tracker.stamp is None
        looks = [*watch_stamps(stamp, self.watch), stamp] if first else [stamp]
        for when in looks:
            seen = self.door.points_to_map(self._look(state.human_pos[b][m]))
            tracks = tracker.update(
                np.concatenate([seen, state.human_radius[b][m][:, None]], axis=1), when
            )
        return tracks[:, 1:6]

    def _look(self, xy: np.ndarray) -> np.ndarray:
        if self.rng is None or self.sigma == 0:
            return xy.copy()
        return xy + self.rng.normal(0.0, self.sigma, xy.shape)

    def people(self, state: WorldState, b: int, stamp: float) -> np.ndarray:
        """(N, 5) x, y, vx, vy, radius in map of scene `b`'s people, as seen."""
        if self.tracker is not None:
            return self._tracked(self.tracker, state, b, stamp)
        m = state.mask[b]
        true = state.human_pos[b]
        seen = self._look(true)
        if self.previous is None:
            self.previous = self._look(true)
        velocity = (seen - self.previous) / self.cfg.time_step
        self.previous = seen
        return np.concatenate(
            [
                self.door.points_to_map(seen[m]),
                self.door.vectors_to_map(velocity[m]),
                state.human_radius[b][m][:, None],
            ],
            axis=1,
        )
