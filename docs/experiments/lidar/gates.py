"""Two gates leg_tracker-style trackers use against clutter, tried on the development scans
(issue 28's phantoms: confirmed tracks per empty-room scan against tracked recall).

negative_2.bag has no odometry, so each laser's motion is estimated by scan matching
(point-to-point ICP of each scan to the one before, chained: the robot drives at about 0.6
m/s), and the detections are tracked in that odometry frame (`scan_tracker("metric")`, the
shipped detector). Then a confirmed track is shown only if
  - free space: the cell (5 cm) where it was born had been seen free before (log-odds of a
    local occupancy grid, every beam traced, below THRESHOLD: leg_tracker's in-free-space
    test), or
  - moved: it has moved at least D from where it was born (once, then always).
The last row is the README's measure (tracked in the laser's frame, no gate) on the same
scans. The shipped forest was fitted on these very scans, so every figure here is in-sample, an
upper bound on what the gate would do on the final split (not read).

Run: python docs/experiments/lidar/gates.py
"""

from __future__ import annotations

import numba as nb
import numpy as np
from scipy.spatial import cKDTree

from elevnav.perception import scoring
from elevnav.perception.bags import LaserScan
from elevnav.perception.detector import PeopleDetector
from elevnav.perception.tracker import PeopleTracker, scan_tracker

CELL, SIZE = 0.05, 2400  # a 120 m grid around the first pose
FREE, OCCUPIED, LOW, HIGH = -0.4, 0.85, -2.0, 3.5  # log-odds per beam, clamps


def points(s: LaserScan) -> np.ndarray:
    """(P, 2) the scan's valid returns in its laser's frame."""
    a = s.angle_min + np.arange(len(s.ranges)) * s.angle_increment
    ok = np.isfinite(s.ranges) & (s.ranges > s.range_min) & (s.ranges < s.range_max)
    return np.c_[s.ranges[ok] * np.cos(a[ok]), s.ranges[ok] * np.sin(a[ok])]


def icp(src: np.ndarray, dst: np.ndarray, steps: int = 30, reach: float = 0.3) -> np.ndarray:
    """The 3 x 3 rigid transform taking points `src` onto `dst` (point to point)."""
    tree, t = cKDTree(dst), np.eye(3)
    for _ in range(steps):
        moved = src @ t[:2, :2].T + t[:2, 2]
        d, i = tree.query(moved, distance_upper_bound=reach)
        near = np.isfinite(d)
        if near.sum() < 20:
            break
        a, b = moved[near], dst[i[near]]
        u, _, vt = np.linalg.svd((a - a.mean(0)).T @ (b - b.mean(0)))
        r = vt.T @ u.T
        if np.linalg.det(r) < 0:
            vt[1] *= -1
            r = vt.T @ u.T
        step = np.eye(3)
        step[:2, :2], step[:2, 2] = r, b.mean(0) - r @ a.mean(0)
        t = step @ t
        if np.hypot(*step[:2, 2]) < 1e-5:
            break
    return t


def poses(scans: list[LaserScan]) -> list[np.ndarray]:
    """Each scan's laser pose in the first one's frame, by chained ICP."""
    out, pts = [np.eye(3)], [points(s) for s in scans]
    for k in range(1, len(scans)):
        out.append(out[-1] @ icp(pts[k], pts[k - 1]))
    return out


@nb.njit(cache=True)
def trace(grid, ox, oy, ends, hit):
    """Add one scan's beams from (ox, oy) to `ends` (B, 2) to the log-odds `grid`."""
    for b in range(ends.shape[0]):
        x0, y0 = ox / CELL + SIZE / 2, oy / CELL + SIZE / 2
        x1, y1 = ends[b, 0] / CELL + SIZE / 2, ends[b, 1] / CELL + SIZE / 2
        n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
        for k in range(n - 1 if hit[b] else n):
            i, j = int(x0 + (x1 - x0) * k / n), int(y0 + (y1 - y0) * k / n)
            if 0 <= i < SIZE and 0 <= j < SIZE:
                grid[i, j] = max(LOW, grid[i, j] + FREE)
        i, j = int(x1), int(y1)
        if hit[b] and 0 <= i < SIZE and 0 <= j < SIZE:
            grid[i, j] = min(HIGH, grid[i, j] + OCCUPIED)


def tracked(
    detector: PeopleDetector, scans: list[LaserScan], labels: list[np.ndarray] | None
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, float, float]]:
    """Per scan, in the odometry frame: the laser's position, its labels, the confirmed tracks
    (M, 6), and for each track the log-odds where it was born and its largest distance from
    there (a track's birth is the scan where its id first appears, tentative or not)."""
    grid = np.zeros((SIZE, SIZE))
    tracker, born, out = PeopleTracker(scan_tracker("metric")), {}, []
    for k, (s, t) in enumerate(zip(scans, poses(scans), strict=True)):
        people = scoring.scored_people(detector, s)
        xy = people[:, :2] @ t[:2, :2].T + t[:2, 2]
        shown = tracker.update(np.c_[xy, people[:, 2:]], s.stamp)
        for row in tracker.tracks:
            i, j = np.floor(row[1:3] / CELL + SIZE / 2).astype(int)
            born.setdefault(int(row[0]), [row[1:3].copy(), grid[i, j], 0.0])
        for row in tracker.tracks:
            b = born[int(row[0])]
            b[2] = max(b[2], float(np.hypot(*(row[1:3] - b[0]))))
        a = s.angle_min + np.arange(len(s.ranges)) * s.angle_increment
        hit = np.isfinite(s.ranges) & (s.ranges > s.range_min) & (s.ranges < s.range_max)
        r = np.where(hit, s.ranges, s.range_max)
        ends = np.c_[r * np.cos(a), r * np.sin(a)] @ t[:2, :2].T + t[:2, 2]
        trace(grid, t[0, 2], t[1, 2], ends, hit)
        label = None if labels is None else labels[k] @ t[:2, :2].T + t[:2, 2]
        odds = np.array([born[int(i)][1] for i in shown[:, 0]])
        moved = np.array([born[int(i)][2] for i in shown[:, 0]])
        out.append((t[:2, 2], label, shown, odds, moved))
    return out


def main() -> None:
    folder = scoring.data_dir()
    if folder is None:
        raise SystemExit("no lidar-legs data (../shared/data/lidar-legs): nothing to measure")
    detector = PeopleDetector()
    rooms = [tracked(detector, s, None) for s in scoring.empty_rooms(folder, "first").values()]
    bags = [
        tracked(detector, [s for s, _ in b], [x for _, x in b])
        for b in scoring.labelled(folder, (1, 2, 3, 4)).values()
    ]
    gates = {"none": lambda odds, moved: np.ones(len(odds), bool)}
    for threshold in (0.0, -0.5, -1.5):
        gates[f"free space, log-odds < {threshold}"] = lambda o, m, c=threshold: o < c
    for d in (0.1, 0.2, 0.3, 0.5):
        gates[f"moved >= {d} m"] = lambda o, m, c=d: m >= c
    print(
        "| gate (development scans, in-sample) | confirmed tracks per empty-room scan "
        "| tracked recall |"
    )
    print("|---|---:|---:|")
    for name, gate in gates.items():
        near = scans = found = total = 0
        for laser in rooms:
            for at, _, shown, odds, moved in laser:
                keep = shown[gate(odds, moved)]
                near += int((np.hypot(*(keep[:, 1:3] - at).T) <= scoring.NEAR).sum())
                scans += 1
        for bag in bags:
            for _, label, shown, odds, moved in bag:
                keep = shown[gate(odds, moved)]
                d = np.linalg.norm(label[:, None] - keep[None, :, 1:3], axis=2)
                hit = (d <= keep[None, :, 5]).any(1)  # scoring.tracks_found's measure
                found, total = found + int(hit.sum()), total + len(label)
        print(f"| {name} | {near / scans:.3f} | {found / total:.3f} |")
    tracker = scan_tracker("metric")
    laser = scoring.phantoms(detector, scoring.empty_rooms(folder, "first"), tracker)["tracks"]
    recall = scoring.tracked_recall(detector, scoring.labelled(folder, (1, 2, 3, 4)), tracker)
    print(
        f"| none, tracked in the laser's frame (the README's measure) | {laser:.3f} "
        f"| {recall['all']:.3f} |"
    )


if __name__ == "__main__":
    main()
