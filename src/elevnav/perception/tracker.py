"""People tracked over scans: `PeopleTracker.update(detections, stamp)` -> confirmed tracks.

Each track is a constant-velocity Kalman filter on (x, y, vx, vy) with white-noise
acceleration. At every update the tracks are predicted to the new stamp and matched to the
detections by `scipy.optimize.linear_sum_assignment` on the Mahalanobis distance of the
predicted position (pairs beyond the gate are never matched). A detection left over starts a
tentative track, standing still; a track is confirmed after `confirm_hits` matches with no
miss between them, and lives through `max_misses` updates without a match (a short
occlusion keeps its id: it is predicted on at its velocity); a tentative track that misses
once is dropped. With leg scores (a fourth detection column, `PeopleDetector.detect(...,
scored=True)`), a confirmed track is shown only while the mean score of its matched
detections is at least `confirm_score`: clutter that looks like a leg now and then, scan
after scan at the same place, stays hidden where a person's legs score high (leg_tracker's
confidence, as a mean). Frames are the caller's: detections in `odom` or `map` give tracks there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
    leg classifier's scores by cross-validation (`benchmarks/lidar_legs.py --fit`, recorded
    in its file)."""
    from elevnav.perception.classifier import load_leg_classifier

    chosen = load_leg_classifier().about.get("tracker", {}).get("chosen", {})
    return tracker_preset(name, **chosen)


class PeopleTracker:
    """Tracks people from per-scan detections (see the module's doc)."""

    def __init__(self, config: TrackerConfig | None = None):
        self.config = config or TrackerConfig()
        self.reset()

    def reset(self) -> None:
        """Forget every track (ids start again at 0)."""
        self.x = np.zeros((0, 4))
        self.P = np.zeros((0, 4, 4))
        self.radius = np.zeros(0)
        self.score = np.zeros(0)
        self.ids = np.zeros(0, np.int64)
        self.hits = np.zeros(0, np.int64)
        self.misses = np.zeros(0, np.int64)
        self.confirmed = np.zeros(0, bool)
        self.stamp: float | None = None
        self.next_id = 0

    def predict(self, dt: float) -> None:
        """Move every track `dt` seconds on at its velocity (its covariance grows)."""
        if not len(self.x):
            return
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        q = self.config.acceleration_noise**2
        a, b, c = q * dt**3 / 3, q * dt**2 / 2, q * dt
        Q = np.array([[a, 0, b, 0], [0, a, 0, b], [b, 0, c, 0], [0, b, 0, c]])
        self.x = self.x @ F.T
        self.P = F @ self.P @ F.T + Q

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
        self.predict(0.0 if self.stamp is None else stamp - self.stamp)
        self.stamp = stamp
        cfg = self.config
        rows, cols = self._match(det[:, :2])
        matched = np.zeros(len(self.x), bool)
        matched[rows] = True
        if len(rows):
            P = self.P[rows]
            S = P[:, :2, :2] + cfg.position_noise**2 * np.eye(2)
            K = P[:, :, :2] @ np.linalg.inv(S)  # (m, 4, 2) Kalman gains
            innovation = det[cols, :2] - self.x[rows, :2]
            self.x[rows] += (K @ innovation[:, :, None])[:, :, 0]
            self.P[rows] = P - K @ P[:, :2, :]
            a = cfg.radius_smoothing
            self.radius[rows] = (1 - a) * self.radius[rows] + a * det[cols, 2]
            self.score[rows] += det[cols, 3]
        self.hits = np.where(matched, self.hits + 1, self.hits)
        self.misses = np.where(matched, 0, self.misses + 1)
        self.confirmed |= self.hits >= cfg.confirm_hits
        alive = np.where(self.confirmed, self.misses <= cfg.max_misses, self.misses == 0)
        self._keep(alive)
        born = np.ones(len(det), bool)
        born[cols] = False
        self._birth(det[born])
        show = self.confirmed & (self.score >= cfg.confirm_score * self.hits)
        out = np.concatenate(
            [self.ids[show, None].astype(np.float64), self.x[show], self.radius[show, None]], 1
        )
        return out[np.argsort(out[:, 0], kind="stable")]

    def _match(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not len(self.x) or not len(z):
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        cfg = self.config
        S = self.P[:, :2, :2] + cfg.position_noise**2 * np.eye(2)
        d = z[None, :, :] - self.x[:, None, :2]
        m2 = np.einsum("tki,tij,tkj->tk", d, np.linalg.inv(S), d)
        far = (m2 > cfg.gate**2) | (np.linalg.norm(d, axis=2) > cfg.max_jump)
        cost = np.where(far, 1e9, m2)
        rows, cols = linear_sum_assignment(cost)
        ok = ~far[rows, cols]
        return rows[ok], cols[ok]

    def _keep(self, keep: np.ndarray) -> None:
        for name in ("x", "P", "radius", "score", "ids", "hits", "misses", "confirmed"):
            setattr(self, name, getattr(self, name)[keep])

    def _birth(self, det: np.ndarray) -> None:
        n = len(det)
        cfg = self.config
        x = np.concatenate([det[:, :2], np.zeros((n, 2))], 1)
        P = np.zeros((n, 4, 4))
        P[:, 0, 0] = P[:, 1, 1] = cfg.position_noise**2
        P[:, 2, 2] = P[:, 3, 3] = cfg.initial_speed**2
        self.x = np.concatenate([self.x, x])
        self.P = np.concatenate([self.P, P])
        self.radius = np.concatenate([self.radius, det[:, 2]])
        self.score = np.concatenate([self.score, det[:, 3]])
        self.ids = np.concatenate([self.ids, self.next_id + np.arange(n)])
        self.next_id += n
        self.hits = np.concatenate([self.hits, np.ones(n, np.int64)])
        self.misses = np.concatenate([self.misses, np.zeros(n, np.int64)])
        self.confirmed = np.concatenate([self.confirmed, np.full(n, cfg.confirm_hits <= 1)])
