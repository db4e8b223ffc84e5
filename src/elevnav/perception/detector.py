"""People in a 2-D laser scan: `PeopleDetector.detect(ranges, angle_min, angle_increment)`.

What it does, in order, and why:

1. **Valid returns only**: finite ranges within [range_min, range_max] (REP 117's +-inf and
   NaN say "no return"), as points in the laser frame.
2. **The known cabin removed** (optional, `walls=` in the laser frame): returns within
   `wall_margin` of a wall or the door frame are not people; a robot that knows where the
   door is knows these.
3. **Segments**: consecutive returns closer than `cluster_dist` form one cluster (a leg seen
   at 2 m by a 0.35-degree lidar gives about ten returns 1 cm apart; two legs side by side
   often make one cluster, which real labels also call a leg). Clusters of fewer than
   `min_points` returns are dropped: noise.
4. **Leg-shaped clusters**: each cluster's shape features (`cluster_features`: width, fitted
   circle, straightness, spread, ...) are scored by a random forest fitted on real
   labelled scans (`elevnav.perception.classifier`; `experiments/lidar_legs.py --fit`); a
   cluster is a leg if its width is at most `leg_width` and its score at least the
   classifier's threshold. Walls, table legs and door edges are mostly straight or too wide:
   the classifier is what separates a leg from clutter, which a size test alone does not.
   Inside a known cabin (`cabin=`, its outline in the laser frame), every leg-sized cluster
   is a leg, whatever its score: with the walls removed, what is left there is people or
   things the robot must not drive into either, and the forest, fitted to reject a room's
   clutter, misses legs that every size test finds (README: simulated people found).
   A leg's centre lies `leg_radius` x pi / 4 behind its returns' centroid: the returns lie
   on the near half of the leg, whose mean depth seen from afar is pi / 4 of its radius in
   front of its centre (two legs side by side in one cluster alike: both centres lie on the
   person's centre line).
5. **People from legs**: legs within `pair_dist` of each other are paired, nearest pairs
   first, into a person at their midpoint whose radius covers both legs (at least
   `person_radius`); an unpaired leg (the other hidden) is a person at that leg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from elevnav.config import check_field, named_preset
from elevnav.perception.classifier import FEATURES, LegClassifier, load_leg_classifier

__all__ = [
    "DetectorConfig",
    "DETECTOR_PRESETS",
    "detector_preset",
    "PeopleDetector",
    "Clusters",
    "scan_points",
    "inside_polygon",
    "segment",
    "cluster_features",
    "FEATURES",
]


@dataclass(frozen=True)
class DetectorConfig:
    """A people detector's settings, in the world's units (metres for the metric world)."""

    cluster_dist: float = 0.13
    """Neighbouring returns farther apart than this start a new cluster."""
    min_points: int = 3
    """Clusters with fewer returns are dropped."""
    leg_width: float = 0.5
    """A leg's cluster is at most this wide (first to last return; two legs side by side
    often make one cluster, which real labels call a leg)."""
    pair_dist: float = 0.35
    """Two legs whose centres are at most this far apart are one person (the largest of
    0.45, 0.40, 0.35 m whose detector finds >= 0.97 of the simulated people it sees at 8 in
    the paper world, 200 validation scenes of seed 0: farther, legs of two people side by
    side pair into one between them)."""
    person_radius: float = 0.25
    """The least radius of a detected person."""
    leg_radius: float = 0.06
    """A leg's radius: a leg's centre lies pi / 4 of it behind its returns' centroid."""
    wall_margin: float = 0.05
    """Returns within this of a known wall are the wall's."""
    min_range: float = 0.05
    """Returns nearer than this are ignored (the robot's own body)."""
    max_range: float = math.inf
    """Returns farther than this are ignored."""

    def __post_init__(self) -> None:
        for name in ("cluster_dist", "leg_width", "pair_dist", "person_radius", "leg_radius"):
            v = getattr(self, name)
            check_field(self, name, math.isfinite(v) and v > 0, "must be finite and > 0")
        check_field(self, "min_points", self.min_points >= 3, "must be >= 3 (a circle fit)")
        check_field(self, "wall_margin", self.wall_margin >= 0, "must be >= 0")
        check_field(
            self,
            "min_range",
            0 <= self.min_range < self.max_range,
            f"must be >= 0 and below max_range ({self.max_range!r})",
        )


DETECTOR_PRESETS: dict[str, DetectorConfig] = {
    # Real lidars and the metric world (metres).
    "metric": DetectorConfig(),
    # The paper world's units: its people are the metric world's x 4 (elevnav.world.lidar).
    "paper": DetectorConfig(
        cluster_dist=0.52,
        leg_width=2.0,
        pair_dist=1.4,
        person_radius=1.0,
        leg_radius=0.24,
        wall_margin=0.2,
        min_range=0.2,
    ),
}


def detector_preset(name: str, **overrides: object) -> DetectorConfig:
    """The named detector settings (`metric` or `paper`) with keyword overrides applied."""
    return named_preset(DETECTOR_PRESETS, name, "detector preset", **overrides)


@dataclass(frozen=True)
class Clusters:
    """A scan's clusters: their returns `points` (P, 2) in beam order, `start` and `stop`
    (C,) index ranges into them, `features` (C, len(FEATURES)), and the scan's angle
    between beams."""

    points: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    features: np.ndarray
    resolution: float

    def centroids(self) -> np.ndarray:
        """(C, 2) each cluster's mean return."""
        sums = np.add.reduceat(self.points, self.start, axis=0) if len(self.start) else None
        if sums is None:
            return np.zeros((0, 2))
        return sums / (self.stop - self.start)[:, None]


def scan_points(
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float = 0.0,
    range_max: float = math.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """The valid returns of a scan as (P, 2) points in the laser frame, and their beam index."""
    r = np.asarray(ranges, dtype=np.float64)
    if r.ndim != 1:
        raise ValueError(f"ranges must be one scan (n,), got shape {r.shape}")
    if not (math.isfinite(angle_min) and math.isfinite(angle_increment) and angle_increment > 0):
        raise ValueError(
            f"angle_min ({angle_min}) must be finite and angle_increment ({angle_increment}) "
            "finite and > 0"
        )
    with np.errstate(invalid="ignore"):
        keep = np.isfinite(r) & (r >= range_min) & (r <= range_max) & (r > 0)
    beam = np.flatnonzero(keep)
    a = angle_min + angle_increment * beam
    return np.stack([r[beam] * np.cos(a), r[beam] * np.sin(a)], 1), beam


def segment(
    points: np.ndarray, cluster_dist: float, min_points: int
) -> tuple[np.ndarray, np.ndarray]:
    """Clusters of consecutive points at most `cluster_dist` apart: (start, stop) index
    ranges of those with at least `min_points` points."""
    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    gaps = np.hypot(*np.diff(points, axis=0).T) > cluster_dist
    start = np.concatenate([[0], np.flatnonzero(gaps) + 1])
    stop = np.concatenate([start[1:], [n]])
    keep = stop - start >= min_points
    return start[keep], stop[keep]


@nb.njit(cache=True, error_model="numpy")
def cluster_features(
    points: np.ndarray,
    start: np.ndarray,
    stop: np.ndarray,
    ranges_before: np.ndarray,
    ranges_after: np.ndarray,
) -> np.ndarray:
    """(C, len(FEATURES)) the shape features of each cluster points[start:stop]; the ranges
    of the valid returns just outside each end (inf: none) tell an occluded edge."""
    C = start.shape[0]
    out = np.zeros((C, 11))
    for c in range(C):
        p = points[start[c] : stop[c]]
        n = p.shape[0]
        mx, my = 0.0, 0.0
        for i in range(n):
            mx += p[i, 0]
            my += p[i, 1]
        mx /= n
        my /= n
        sxx, syy, sxy = 0.0, 0.0, 0.0
        for i in range(n):
            dx, dy = p[i, 0] - mx, p[i, 1] - my
            sxx += dx * dx
            syy += dy * dy
            sxy += dx * dy
        spread = math.sqrt((sxx + syy) / n)
        # Smaller eigenvalue of the scatter: the RMS distance to the best line.
        tr, det = sxx + syy, sxx * syy - sxy * sxy
        small = tr / 2 - math.sqrt(max(tr * tr / 4 - det, 0.0))
        line = math.sqrt(max(small, 0.0) / n)
        # Circle by the algebraic (Kasa) fit on centred coordinates: solve for the centre.
        suu, svv, suv, suuu, svvv, suvv, svuu = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        for i in range(n):
            u, v = p[i, 0] - mx, p[i, 1] - my
            suu += u * u
            svv += v * v
            suv += u * v
            suuu += u * u * u
            svvv += v * v * v
            suvv += u * v * v
            svuu += v * u * u
        den = 2.0 * (suu * svv - suv * suv)
        if abs(den) > 1e-18:
            uc = (svv * (suuu + suvv) - suv * (svvv + svuu)) / den
            vc = (suu * (svvv + svuu) - suv * (suuu + suvv)) / den
            radius = math.sqrt(uc * uc + vc * vc + (suu + svv) / n)
            res = 0.0
            for i in range(n):
                d = math.hypot(p[i, 0] - mx - uc, p[i, 1] - my - vc) - radius
                res += d * d
            res = math.sqrt(res / n)
        else:
            radius, res = 1e3, 0.0
        length, sq = 0.0, 0.0
        for i in range(n - 1):
            d = math.hypot(p[i + 1, 0] - p[i, 0], p[i + 1, 1] - p[i, 1])
            length += d
            sq += d * d
        mean = length / (n - 1)
        jitter = math.sqrt(max(sq / (n - 1) - mean * mean, 0.0))
        dist = math.hypot(mx, my)
        occ = 0.0
        if ranges_before[c] < math.hypot(p[0, 0], p[0, 1]):
            occ += 1.0
        if ranges_after[c] < math.hypot(p[n - 1, 0], p[n - 1, 1]):
            occ += 1.0
        # Bulge: how far the nearest return lies in front of the end points' chord.
        ax, ay, bx, by = p[0, 0], p[0, 1], p[n - 1, 0], p[n - 1, 1]
        cl = math.hypot(bx - ax, by - ay)
        depth = 0.0
        if cl > 0:
            nx, ny = -(by - ay) / cl, (bx - ax) / cl
            if nx * (ax + bx) + ny * (ay + by) > 0:  # the normal pointing towards the laser
                nx, ny = -nx, -ny
            for i in range(n):
                depth = max(depth, (p[i, 0] - ax) * nx + (p[i, 1] - ay) * ny)
        out[c, 0] = n
        out[c, 1] = cl
        out[c, 2] = spread
        out[c, 3] = min(radius, 1e3)
        out[c, 4] = res
        out[c, 5] = line
        out[c, 6] = length
        out[c, 7] = jitter
        out[c, 8] = dist
        out[c, 9] = occ
        out[c, 10] = depth
    return out


def _near_walls(points: np.ndarray, walls: np.ndarray, margin: float) -> np.ndarray:
    """(P,) whether each point lies within `margin` of any wall segment (M, 2, 2)."""
    a, b = walls[:, 0], walls[:, 1]
    e = b - a
    den = np.maximum((e * e).sum(1), 1e-18)
    t = np.clip(((points[:, None] - a) * e).sum(2) / den, 0.0, 1.0)
    closest = a + t[..., None] * e
    return np.any(np.linalg.norm(points[:, None] - closest, axis=2) <= margin, 1)


class PeopleDetector:
    """Finds people in 2-D laser scans (see the module's doc for how)."""

    def __init__(
        self,
        config: DetectorConfig | None = None,
        classifier: LegClassifier | None = None,
    ):
        self.config = config or DetectorConfig()
        self.classifier = classifier if classifier is not None else load_leg_classifier()
        self.scale = self.config.person_radius / DETECTOR_PRESETS["metric"].person_radius

    def clusters(
        self,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        walls: np.ndarray | None = None,
    ) -> Clusters:
        """The scan's clusters with their shape features (steps 1-3 of the module's doc)."""
        cfg = self.config
        r = np.asarray(ranges, dtype=np.float64)
        points, beam = scan_points(r, angle_min, angle_increment, cfg.min_range, cfg.max_range)
        if walls is not None and len(points):
            w = np.asarray(walls, dtype=np.float64)
            if w.ndim != 3 or w.shape[1:] != (2, 2) or not np.isfinite(w).all():
                raise ValueError(f"walls must be finite (M, 2, 2) segments, got shape {w.shape}")
            if len(w):
                keep = ~_near_walls(points, w, cfg.wall_margin)
                points, beam = points[keep], beam[keep]
        start, stop = segment(points, cfg.cluster_dist, cfg.min_points)
        rng = np.hypot(points[:, 0], points[:, 1])
        before = np.where(start > 0, rng[np.maximum(start - 1, 0)], np.inf)
        after = np.where(stop < len(points), rng[np.minimum(stop, len(points) - 1)], np.inf)
        feats = cluster_features(points, start, stop, before, after)
        return Clusters(points, start, stop, feats, float(angle_increment))

    def legs(
        self, clusters: Clusters, cabin: np.ndarray | None = None, scored: bool = False
    ) -> np.ndarray:
        """(L, 3) x, y, radius of the clusters that are legs (step 4); `cabin` (V, 2), a known
        cabin's outline in the laser frame, inside which every leg-sized cluster is a leg.
        `scored`: (L, 4), the classifier's leg score last (1 for a leg trusted in the cabin)."""
        f = clusters.features
        leg = f[:, 1] <= self.config.leg_width if len(f) else np.zeros(0, bool)
        if not leg.any():
            return np.zeros((0, 4 if scored else 3))
        centre = clusters.centroids()
        judged = leg.copy()
        if cabin is not None:
            judged &= ~inside_polygon(centre, _polygon(cabin))
        score = np.ones(len(f))
        if judged.any():
            score[judged] = self.classifier.score(f[judged], self.scale, clusters.resolution)
            leg[judged] = score[judged] >= self.classifier.threshold
        centre = centre[leg]
        radius = np.clip(f[leg, 1] / 2, 0.2 * self.config.person_radius, None)
        dist = np.maximum(np.hypot(centre[:, 0], centre[:, 1]), 1e-9)
        centre = centre * ((dist + self.config.leg_radius * math.pi / 4) / dist)[:, None]
        columns = [centre, radius[:, None]] + ([score[leg, None]] if scored else [])
        return np.concatenate(columns, 1)

    def detect(
        self,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        walls: np.ndarray | None = None,
        cabin: np.ndarray | None = None,
        scored: bool = False,
    ) -> np.ndarray:
        """(K, 3) x, y, radius of the people in one scan, in the laser frame. `walls`
        (M, 2, 2), in the laser frame, are known walls whose returns are not people; `cabin`
        (V, 2), a known cabin's outline in the laser frame, inside which every leg-sized
        cluster is a leg (the module's doc, step 4). `scored`: (K, 4), each person's leg
        score last (the mean of its legs'), which `PeopleTracker.update` takes."""
        clusters = self.clusters(ranges, angle_min, angle_increment, walls)
        legs = self.legs(clusters, cabin, scored)
        return pair_legs(legs, self.config.pair_dist, self.config.person_radius)


def _polygon(outline: np.ndarray) -> np.ndarray:
    p = np.asarray(outline, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3 or not np.isfinite(p).all():
        raise ValueError(f"cabin must be a finite (V, 2) outline with V >= 3, got shape {p.shape}")
    return p


def inside_polygon(points: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """(P,) whether each of (P, 2) points lies inside the polygon of (V, 2) vertices (even-odd
    rule: a ray to +x crosses its edges an odd number of times)."""
    a, b = outline, np.roll(outline, -1, axis=0)
    x, y = points[:, None, 0], points[:, None, 1]
    spans = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (spans & (x < cross)).sum(1) % 2 == 1


def pair_legs(legs: np.ndarray, pair_dist: float, person_radius: float) -> np.ndarray:
    """(K, 3) people from (L, 3) legs: the nearest pairs within `pair_dist` first, each a
    person at their midpoint (radius: both legs inside, at least person_radius); any leg left
    is a person at that leg. Columns after the third (a leg score) are carried over, a pair's
    as the mean of its legs'."""
    n = len(legs)
    if n == 0:
        return np.zeros((0, legs.shape[1] if legs.ndim == 2 else 3))
    d = np.linalg.norm(legs[:, None, :2] - legs[None, :, :2], axis=2)
    iu, ju = np.triu_indices(n, 1)
    order = np.argsort(d[iu, ju], kind="stable")
    used = np.zeros(n, bool)
    people = []
    for k in order:
        i, j = iu[k], ju[k]
        if d[i, j] > pair_dist:
            break
        if used[i] or used[j]:
            continue
        used[i] = used[j] = True
        mid = (legs[i, :2] + legs[j, :2]) / 2
        r = max(d[i, j] / 2 + max(legs[i, 2], legs[j, 2]), person_radius)
        people.append([mid[0], mid[1], r, *(legs[i, 3:] + legs[j, 3:]) / 2])
    for i in np.flatnonzero(~used):
        people.append([legs[i, 0], legs[i, 1], person_radius, *legs[i, 3:]])
    return np.asarray(people, dtype=np.float64).reshape(-1, legs.shape[1])
