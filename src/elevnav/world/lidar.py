"""A simulated 2-D lidar at leg height: rays cast against the cabin's walls and door frame
and the people (one circle each, or two legs), with range noise and dropouts.

A scan follows ROS's `sensor_msgs/LaserScan` (REP 117): beam i looks at
angle_min + i x angle_increment in the laser frame (x forward, y left); a beam with no return
within range_max reads +inf, one closer than range_min -inf. The laser sits at `mount`
(x, y, yaw) in the robot's base frame. People are seen as two legs by default: leg circles
`leg_offset` either side of the person's centre across the way they face, which is the way
they walk (faster than `LidarConfig.still_speed`) or, standing, the door (-y in the cabin
frame: people in a lift face its door).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from elevnav.config import check_field, named_preset
from elevnav.world.config import WorldConfig
from elevnav.world.geometry import robot_walls

__all__ = [
    "LidarConfig",
    "LIDAR_PRESETS",
    "lidar_preset",
    "lidar_for",
    "sensor_scale",
    "Scan",
    "cast_rays",
    "people_circles",
    "scan_scenes",
    "HIT_NONE",
    "HIT_WALL",
]

HIT_NONE = -1
"""`Scan.hit` of a beam that returned nothing."""
HIT_WALL = -2
"""`Scan.hit` of a beam that hit a wall or the door frame (people's hits are their index)."""


@dataclass(frozen=True)
class LidarConfig:
    """A 2-D lidar's settings (metres, radians, in the world's units)."""

    beams: int = 1600
    """Beams per scan."""
    angle_min: float = -math.pi
    """Angle of the first beam in the laser frame."""
    fov: float = 2 * math.pi
    """Field of view; beams are fov / beams apart (a full turn: the last beam is not the
    first again)."""
    range_min: float = 0.2
    """Returns closer than this read -inf."""
    range_max: float = 25.0
    """No return within this reads +inf."""
    range_noise: float = 0.01
    """Standard deviation of the Gaussian noise on every return."""
    dropout: float = 0.0
    """Probability that a beam returns nothing (+inf)."""
    mount: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The laser's pose (x forward, y left, yaw) in the robot's base frame."""
    legs: bool = True
    """People are two legs (the real sensor at leg height); False: one circle of their radius."""
    leg_radius: float = 0.06
    """Radius of a leg."""
    leg_offset: float = 0.1
    """Distance of each leg's centre from the person's centre."""
    still_speed: float = 0.05
    """People slower than this are standing: their legs face the door."""

    def __post_init__(self) -> None:
        for name in ("fov", "range_min", "leg_radius", "still_speed"):
            check_field(self, name, getattr(self, name) > 0, "must be > 0")
        check_field(self, "beams", self.beams >= 1, "must be >= 1")
        check_field(self, "fov", self.fov <= 2 * math.pi + 1e-12, "must be <= 2 pi")
        check_field(self, "range_max", self.range_max > self.range_min, "must be > range_min")
        check_field(self, "range_noise", self.range_noise >= 0, "must be >= 0")
        check_field(self, "dropout", 0 <= self.dropout < 1, "must be in [0, 1)")
        check_field(self, "leg_offset", self.leg_offset >= self.leg_radius, "must be >= leg_radius")
        values = (self.angle_min, self.range_max, self.range_noise, *self.mount)
        check_field(
            self, "angle_min", all(math.isfinite(v) for v in values), "and mount must be finite"
        )

    @property
    def angle_increment(self) -> float:
        """Angle between neighbouring beams."""
        return self.fov / self.beams

    @property
    def angles(self) -> np.ndarray:
        """(beams,) each beam's angle in the laser frame."""
        return self.angle_min + self.angle_increment * np.arange(self.beams)


LIDAR_PRESETS: dict[str, LidarConfig] = {
    # Slamtec RPLIDAR A3 (the paper's sensor) at 10 Hz: 16 000 samples/s, 0.225 degrees apart,
    # 0.2-25 m; 1 cm range noise (its datasheet: under 1 % of the range up to 3 m). Legs 12 cm
    # thick, 20 cm apart centre to centre: the metric world's people (radius 0.25 m).
    "rplidar-a3": LidarConfig(),
    # The same sensor in the paper world's units: its people (radius 1) are the metric
    # world's x 4, and so are the legs, the range limits and the noise.
    "paper": LidarConfig(
        range_min=0.8,
        range_max=100.0,
        range_noise=0.04,
        leg_radius=0.24,
        leg_offset=0.4,
        still_speed=0.2,
    ),
}


def lidar_preset(name: str, **overrides: object) -> LidarConfig:
    """The named lidar (`rplidar-a3` or `paper`) with keyword overrides applied."""
    return named_preset(LIDAR_PRESETS, name, "lidar preset", **overrides)


def sensor_scale(cfg: WorldConfig) -> str:
    """The sensing presets' name for `cfg`'s units: `paper` for the paper world's (people of
    radius about 1), else `metric` (metres)."""
    return "paper" if cfg.human_radius > 0.5 else "metric"


def lidar_for(cfg: WorldConfig) -> LidarConfig:
    """The lidar preset of `cfg`'s units: `rplidar-a3` in metres, `paper` in its units."""
    return lidar_preset("rplidar-a3" if sensor_scale(cfg) == "metric" else "paper")


class Scan(NamedTuple):
    """B scans: ranges (B, beams) as a LaserScan reads them, the laser's pose (B, 3) x, y, yaw
    in the cabin frame, and what each beam hit (B, beams): a person's index, HIT_WALL or
    HIT_NONE (before noise and dropouts)."""

    ranges: np.ndarray
    pose: np.ndarray
    hit: np.ndarray


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def cast_rays(
    pose: np.ndarray,
    angles: np.ndarray,
    segments: np.ndarray,
    circles: np.ndarray,
    owner: np.ndarray,
    counts: np.ndarray,
    ranges: np.ndarray,
    hit: np.ndarray,
) -> None:
    """Cast every beam of B lasers, writing ranges (B, n) and hit (B, n) in place.

    pose (B, 3) x, y, yaw; angles (n,) in the laser frame; segments (M, 2, 2); circles
    (B, K, 3) x, y, r, of which the first counts[b] are present, owner (B, K) the index each
    circle's hit reports. A beam's range is the nearest forward crossing (inf: none)."""
    for b in range(pose.shape[0]):
        ox, oy = pose[b, 0], pose[b, 1]
        for i in range(angles.shape[0]):
            a = pose[b, 2] + angles[i]
            dx, dy = math.cos(a), math.sin(a)
            best, what = np.inf, -1
            for s in range(segments.shape[0]):
                ax, ay = segments[s, 0, 0], segments[s, 0, 1]
                ex, ey = segments[s, 1, 0] - ax, segments[s, 1, 1] - ay
                den = dx * ey - dy * ex
                if den == 0.0:
                    continue
                wx, wy = ax - ox, ay - oy
                t = (wx * ey - wy * ex) / den
                u = (wx * dy - wy * dx) / den
                if 0.0 < t < best and 0.0 <= u <= 1.0:
                    best, what = t, -2
            for k in range(counts[b]):
                fx, fy = circles[b, k, 0] - ox, circles[b, k, 1] - oy
                r = circles[b, k, 2]
                along = fx * dx + fy * dy
                off2 = fx * fx + fy * fy - along * along
                if off2 >= r * r:
                    continue
                t = along - math.sqrt(r * r - off2)
                if 0.0 < t < best:
                    best, what = t, owner[b, k]
            ranges[b, i] = best
            hit[b, i] = what


def people_circles(
    lidar: LidarConfig, pos: np.ndarray, vel: np.ndarray, radius: np.ndarray, mask: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the lidar sees of B scenes' people: circles (B, K, 3) x, y, r packed first,
    owner (B, K) each circle's person index, counts (B,). Two legs per person (K = 2N) or one
    circle (K = N), as `lidar.legs` says."""
    B, N = mask.shape
    if lidar.legs:
        speed = np.hypot(vel[..., 0], vel[..., 1])
        facing = np.where(
            speed > lidar.still_speed, np.arctan2(vel[..., 1], vel[..., 0]), -math.pi / 2
        )
        across = lidar.leg_offset * np.stack([-np.sin(facing), np.cos(facing)], -1)
        centres = np.stack([pos + across, pos - across], 2).reshape(B, 2 * N, 2)
        radii = np.full((B, 2 * N), lidar.leg_radius)
        present = np.repeat(mask, 2, axis=1)
        index = np.repeat(np.arange(N), 2)
    else:
        centres, radii, present, index = pos, radius, mask, np.arange(N)
    K = centres.shape[1]
    circles = np.zeros((B, K, 3))
    owner = np.full((B, K), HIT_NONE, dtype=np.int64)
    counts = present.sum(1).astype(np.int64)
    for b in range(B):
        keep = present[b]
        circles[b, : counts[b], :2] = centres[b, keep]
        circles[b, : counts[b], 2] = radii[b, keep]
        owner[b, : counts[b]] = index[keep]
    return circles, owner, counts


def scan_scenes(
    lidar: LidarConfig,
    cfg: WorldConfig,
    robot_pos: np.ndarray,
    robot_heading: np.ndarray,
    human_pos: np.ndarray,
    human_vel: np.ndarray,
    human_radius: np.ndarray,
    mask: np.ndarray,
    rng: np.random.Generator | None = None,
) -> Scan:
    """Scan B scenes of `cfg`'s cabin (cabin frame) from robots at robot_pos (B, 2) heading
    robot_heading (B,); noise and dropouts from `rng` (None: a noise-free scan)."""
    mx, my, myaw = lidar.mount
    c, s = np.cos(robot_heading), np.sin(robot_heading)
    pose = np.stack(
        [
            robot_pos[:, 0] + c * mx - s * my,
            robot_pos[:, 1] + s * mx + c * my,
            robot_heading + myaw,
        ],
        1,
    )
    circles, owner, counts = people_circles(lidar, human_pos, human_vel, human_radius, mask)
    B = len(pose)
    ranges = np.empty((B, lidar.beams))
    hit = np.empty((B, lidar.beams), dtype=np.int64)
    cast_rays(pose, lidar.angles, robot_walls(cfg), circles, owner, counts, ranges, hit)
    if rng is not None:
        if lidar.range_noise > 0:
            ranges = ranges + rng.normal(0.0, lidar.range_noise, ranges.shape)
        if lidar.dropout > 0:
            ranges[rng.random(ranges.shape) < lidar.dropout] = np.inf
    ranges[ranges > lidar.range_max] = np.inf
    ranges[ranges < lidar.range_min] = -np.inf
    return Scan(ranges, pose, hit)
