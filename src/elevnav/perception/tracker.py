"""People tracked over scans: `PeopleTracker.update(detections, stamp)` -> confirmed tracks.

Each track is a constant-velocity Kalman filter on (x, y, vx, vy) with white-noise
acceleration. The two axes share one 2 x 2 covariance of (position, velocity): they start
alike, move alike and are measured alike (isotropic noise), so the full 4 x 4 covariance is
two copies of it, and keeping one is exact. At every update the tracks are predicted to the
new stamp and matched to the detections by `scipy.optimize.linear_sum_assignment` on the
Mahalanobis distance of the predicted position (pairs beyond the gate are never matched). A
detection left over starts a tentative track, standing still; a track is confirmed after
`confirm_hits` matches with no miss between them, and lives through `max_misses` updates
without a match (a short occlusion keeps its id: it is predicted on at its velocity); a
tentative track that misses once is dropped. With leg scores (a fourth detection column,
`PeopleDetector.detect(..., scored=True)`), a confirmed track is shown only while the mean
score of its matched detections is at least `confirm_score`: clutter that looks like a leg
now and then, scan after scan at the same place, stays hidden where a person's legs score
high (leg_tracker's confidence, as a mean). Frames are the caller's: detections in `odom` or
`map` give tracks there. The tracks are one table, a row each, stepped by compiled kernels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
from scipy.optimize import linear_sum_assignment

from elevnav.config import check_field, named_preset

__all__ = [
    "TrackerConfig",
    "TRACKER_PRESETS",
    "tracker_preset",
    "scan_tracker",
    "PeopleTracker",
    "TRACK_COLUMNS",
]

TRACK_COLUMNS = ("id", "x", "y", "vx", "vy", "radius")
"""The columns of `PeopleTracker.update`'s rows; 1-5 are `Navigator.decide`'s people."""


@dataclass(frozen=True)
class TrackerConfig:
    """A people tracker's settings, in the world's units (metres for the metric world)."""

    position_noise: float = 0.05
    """Standard deviation of a detection's position."""
    acceleration_noise: float = 0.25
    """Standard deviation of a person's acceleration (white noise), per second squared."""
    initial_speed: float = 0.5
    """Standard deviation of a new track's velocity (it starts at rest)."""
    gate: float = 3.0
    """A detection farther than this many standard deviations from a track's predicted
    position is not that track's."""
    max_jump: float = 0.5
    """Nor is one farther than this, whatever the uncertainty."""
    confirm_hits: int = 3
    """Matches in a row that confirm a track."""
    confirm_score: float = 0.0
    """The least mean leg score of a shown track's detections (0: every confirmed track;
    detections without a score count as 1)."""
    max_misses: int = 5
    """Updates in a row without a match that end a confirmed track."""
    radius_smoothing: float = 0.3
    """Weight of a new detection's radius in the track's running radius."""

    def __post_init__(self) -> None:
        for name in ("position_noise", "acceleration_noise", "initial_speed", "gate", "max_jump"):
            v = getattr(self, name)
            check_field(self, name, math.isfinite(v) and v > 0, "must be finite and > 0")
        for name in ("confirm_hits", "max_misses"):
            check_field(self, name, getattr(self, name) >= 1, "must be >= 1")
        check_field(self, "radius_smoothing", 0 < self.radius_smoothing <= 1, "must be in (0, 1]")
        check_field(self, "confirm_score", 0 <= self.confirm_score <= 1, "must be in [0, 1]")


TRACKER_PRESETS: dict[str, TrackerConfig] = {
    "metric": TrackerConfig(),
    # The paper world's units: lengths x 4 (elevnav.world.lidar's scale).
    "paper": TrackerConfig(
        position_noise=0.2, acceleration_noise=1.0, initial_speed=2.0, max_jump=2.0
    ),
}


def tracker_preset(name: str, **overrides: object) -> TrackerConfig:
    """The named tracker settings (`metric` or `paper`) with keyword overrides applied."""
    return named_preset(TRACKER_PRESETS, name, "tracker preset", **overrides)


def scan_tracker(name: str) -> TrackerConfig:
    """The tracker for the shipped people detector's scored detections: preset `name` with
    the confirmation (`confirm_hits`, `confirm_score`) chosen on real scans for the shipped
    leg classifier's scores by cross-validation (`experiments/lidar_legs.py --fit`, recorded
    in its file)."""
    from elevnav.perception.classifier import load_leg_classifier

    chosen = load_leg_classifier().about.get("tracker", {}).get("chosen", {})
    return tracker_preset(name, **chosen)


# The columns of a tracker's table, one row per track (tentative or confirmed), by id.
_ID, _X, _Y, _VX, _VY, _PP, _PV, _VV, _RADIUS, _SCORE, _HITS, _MISSES, _CONFIRMED = range(13)
_SHOWN = [_ID, _X, _Y, _VX, _VY, _RADIUS]  # TRACK_COLUMNS


@nb.njit(cache=True)
def _predict(tracks: np.ndarray, dt: float, q: float) -> None:
    """Move every track `dt` on at its velocity; its per-axis covariance grows by white
    acceleration noise of variance `q` (in place)."""
    for t in range(tracks.shape[0]):
        pp, pv, vv = tracks[t, _PP], tracks[t, _PV], tracks[t, _VV]
        tracks[t, _X] += dt * tracks[t, _VX]
        tracks[t, _Y] += dt * tracks[t, _VY]
        tracks[t, _PP] = pp + 2 * dt * pv + dt * dt * vv + q * dt**3 / 3
        tracks[t, _PV] = pv + dt * vv + q * dt**2 / 2
        tracks[t, _VV] = vv + q * dt


@nb.njit(cache=True)
def _gated_cost(
    tracks: np.ndarray, z: np.ndarray, r2: float, gate2: float, jump2: float
) -> np.ndarray:
    """(T, K) squared Mahalanobis distance of each detection from each track's predicted
    position; inf beyond the gate or the largest jump."""
    cost = np.empty((tracks.shape[0], z.shape[0]))
    for t in range(tracks.shape[0]):
        s = tracks[t, _PP] + r2
        for k in range(z.shape[0]):
            d2 = (z[k, 0] - tracks[t, _X]) ** 2 + (z[k, 1] - tracks[t, _Y]) ** 2
            m2 = d2 / s
            cost[t, k] = np.inf if m2 > gate2 or d2 > jump2 else m2
    return cost


@nb.njit(cache=True)
def _correct(
    tracks: np.ndarray,
    det: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    r2: float,
    smoothing: float,
    confirm_hits: int,
    max_misses: int,
) -> np.ndarray:
    """Correct each matched track `rows[i]` by detection `cols[i]` (Kalman update, running
    radius, summed score), count hits and misses (in place); return which tracks live on."""
    matched = np.zeros(tracks.shape[0], np.bool_)
    for i in range(rows.shape[0]):
        t, k = rows[i], cols[i]
        matched[t] = True
        pp, pv, vv = tracks[t, _PP], tracks[t, _PV], tracks[t, _VV]
        gain_p, gain_v = pp / (pp + r2), pv / (pp + r2)
        for axis in range(2):
            innovation = det[k, axis] - tracks[t, _X + axis]
            tracks[t, _X + axis] += gain_p * innovation
            tracks[t, _VX + axis] += gain_v * innovation
        tracks[t, _PP] = pp - gain_p * pp
        tracks[t, _PV] = pv - gain_p * pv
        tracks[t, _VV] = vv - gain_v * pv
        tracks[t, _RADIUS] = (1 - smoothing) * tracks[t, _RADIUS] + smoothing * det[k, 2]
        tracks[t, _SCORE] += det[k, 3]
    alive = np.empty(tracks.shape[0], np.bool_)
    for t in range(tracks.shape[0]):
        if matched[t]:
            tracks[t, _HITS] += 1
            tracks[t, _MISSES] = 0
        else:
            tracks[t, _MISSES] += 1
        if tracks[t, _HITS] >= confirm_hits:
            tracks[t, _CONFIRMED] = 1
        if tracks[t, _CONFIRMED]:
            alive[t] = tracks[t, _MISSES] <= max_misses
        else:
            alive[t] = tracks[t, _MISSES] == 0
    return alive


class PeopleTracker:
    """Tracks people from per-scan detections (see the module's doc)."""

    def __init__(self, config: TrackerConfig | None = None):
        self.config = config or TrackerConfig()
        self.reset()

    def reset(self) -> None:
        """Forget every track (ids start again at 0)."""
        self.tracks = np.zeros((0, 13))
        self.stamp: float | None = None
        self.next_id = 0

    def update(self, detections: np.ndarray, stamp: float) -> np.ndarray:
        """Take one scan's (K, 3) x, y, radius detections (or (K, 4), a leg score in [0, 1]
        last) at `stamp` (s, not earlier than the last); return the confirmed tracks (M, 6)
        as TRACK_COLUMNS, by id."""
        det = np.asarray(detections, dtype=np.float64)
        if det.ndim != 2 or det.shape[1] not in (3, 4):
            raise ValueError(
                f"detections must be (K, 3) x, y, radius or (K, 4) with a leg score, "
                f"got shape {det.shape}"
            )
        if not np.isfinite(det).all() or (det[:, 2] <= 0).any():
            raise ValueError("detections must be finite with radius > 0")
        if det.shape[1] == 3:
            det = np.concatenate([det, np.ones((len(det), 1))], 1)
        elif ((det[:, 3] < 0) | (det[:, 3] > 1)).any():
            raise ValueError("detections' leg scores must be in [0, 1]")
        if not math.isfinite(stamp):
            raise ValueError(f"stamp must be finite, got {stamp}")
        if self.stamp is not None and stamp < self.stamp:
            raise ValueError(f"stamp {stamp} is earlier than the last update's ({self.stamp})")
        cfg = self.config
        r2 = cfg.position_noise**2
        if self.stamp is not None and stamp > self.stamp:
            _predict(self.tracks, stamp - self.stamp, cfg.acceleration_noise**2)
        self.stamp = stamp
        rows, cols = np.zeros(0, np.int64), np.zeros(0, np.int64)
        if len(self.tracks) and len(det):
            cost = _gated_cost(self.tracks, det, r2, cfg.gate**2, cfg.max_jump**2)
            rows, cols = linear_sum_assignment(np.where(np.isinf(cost), 1e9, cost))
            ok = ~np.isinf(cost[rows, cols])
            rows, cols = rows[ok], cols[ok]
        alive = _correct(
            self.tracks,
            det,
            rows,
            cols,
            r2,
            cfg.radius_smoothing,
            cfg.confirm_hits,
            cfg.max_misses,
        )
        born = np.ones(len(det), bool)
        born[cols] = False
        self.tracks = np.concatenate([self.tracks[alive], self._births(det[born])])
        t = self.tracks
        show = (t[:, _CONFIRMED] > 0) & (t[:, _SCORE] >= cfg.confirm_score * t[:, _HITS])
        return t[show][:, _SHOWN]  # ids only grow down the table: already by id

    def _births(self, det: np.ndarray) -> np.ndarray:
        """New tracks, standing still, at the detections (K, 4)."""
        n, cfg = len(det), self.config
        new = np.zeros((n, 13))
        new[:, _ID] = self.next_id + np.arange(n)
        new[:, [_X, _Y, _RADIUS, _SCORE]] = det
        new[:, _PP], new[:, _VV] = cfg.position_noise**2, cfg.initial_speed**2
        new[:, _HITS] = 1
        new[:, _CONFIRMED] = cfg.confirm_hits <= 1
        self.next_id += n
        return new
