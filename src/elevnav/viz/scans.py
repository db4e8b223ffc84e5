"""What a robot's lidar sees: a bag's scans with the people the detector and tracker find
(`elevnav detect BAG`): a PNG of six moments and a GIF over time."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from elevnav.perception.bags import LaserScan, read_scans
from elevnav.perception.detector import PeopleDetector, scan_points
from elevnav.perception.tracker import PeopleTracker, TrackerConfig
from elevnav.viz.frames import _pyplot
from elevnav.viz.trajectory import write_gif

__all__ = ["Seen", "watch_bag", "draw_seen", "write_detections"]


@dataclass
class Seen:
    """One scan, its returns (P, 2), its people (K, 4: x, y, radius, leg score) and confirmed
    tracks (M, 6)."""

    scan: LaserScan
    points: np.ndarray
    people: np.ndarray
    tracks: np.ndarray


def watch_bag(
    bag: str | Path,
    topic: str | None = None,
    detector: PeopleDetector | None = None,
    tracker: TrackerConfig | None = None,
) -> list[Seen]:
    """Every scan of `bag` on `topic` through the detector and a tracker, in order."""
    detector = detector or PeopleDetector()
    track = PeopleTracker(tracker)
    out = []
    for s in read_scans(bag, topic):
        points, _ = scan_points(s.ranges, s.angle_min, s.angle_increment, s.range_min, s.range_max)
        people = detector.detect(s.ranges, s.angle_min, s.angle_increment, scored=True)
        out.append(Seen(s, points, people, track.update(people, s.stamp)))
    if not out:
        raise ValueError(f"{bag}: no scans on {topic or 'its LaserScan topic'}")
    return out


def draw_seen(ax, seen: Seen, reach: float, t0: float = 0.0) -> None:
    """One scan on `ax`: returns (grey), people (red circles), tracks (ids), the laser."""
    from matplotlib.patches import Circle

    ax.clear()
    ax.scatter(seen.points[:, 0], seen.points[:, 1], s=3, c="0.3", lw=0)
    for x, y, r, _ in seen.people:
        ax.add_patch(Circle((x, y), r, fill=False, ec="tab:red", lw=1.2))
    for tid, x, y, vx, vy, _ in seen.tracks:
        ax.annotate(f"{int(tid)}", (x, y), color="tab:blue", fontsize=7, ha="center")
        ax.arrow(x, y, vx, vy, color="tab:blue", width=0.005, head_width=0.06)
    ax.plot([0], [0], marker=(3, 0, -90), ms=9, color="k")
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.set_title(
        f"t = {seen.scan.stamp - t0:.1f} s: {len(seen.people)} people, {len(seen.tracks)} tracks",
        fontsize=8,
    )


def write_detections(
    seen: list[Seen], out: str | Path, reach: float = 4.0, frames: int = 120, fps: int = 8
) -> tuple[Path, Path]:
    """`out` (.png): six evenly spaced scans; beside it the same name .gif: up to `frames`
    evenly spaced scans in order."""
    plt = _pyplot(False)
    png = Path(out).with_suffix(".png")
    png.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 3, figsize=(10, 6.8), dpi=90)
    picks = np.linspace(0, len(seen) - 1, 6).astype(int)
    for ax, k in zip(axes.flat, picks):
        draw_seen(ax, seen[k], reach, seen[0].scan.stamp)
    fig.suptitle("laser frame (m): returns, people found (red), confirmed tracks (blue)")
    fig.tight_layout()
    tmp = png.with_name(f".{png.name}.tmp.png")
    fig.savefig(tmp)
    tmp.replace(png)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(4.5, 4.5), dpi=80)
    images = []
    for k in np.unique(np.linspace(0, len(seen) - 1, min(frames, len(seen))).astype(int)):
        draw_seen(ax, seen[k], reach, seen[0].scan.stamp)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    gif = png.with_suffix(".gif")
    tmp = gif.with_name(f".{gif.name}.tmp.gif")
    write_gif(tmp, images, fps)
    tmp.replace(gif)
    return png, gif
