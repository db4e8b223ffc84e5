"""The figure of the robot API's frames (docs/robot/frames.png): map, the door pose, the cabin
frame elevnav decides in, base_link and a person, as `elevnav.robot.Navigator` reads them.

Redraw: python -m elevnav.viz.robot_frames docs/robot/frames.png
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from elevnav.robot.frames import DoorPose
from elevnav.viz.frames import _pyplot
from elevnav.world.config import WorldConfig, preset
from elevnav.world.geometry import robot_walls

__all__ = ["draw_robot_frames"]


def _axes(ax, origin, angle: float, length: float, label: str, color: str) -> None:
    """A frame's x (solid) and y (dashed) axes at `origin`, turned by `angle`, labelled."""
    for k, style in ((0, "-"), (1, "--")):
        a = angle + k * math.pi / 2
        tip = np.asarray(origin) + length * np.array([math.cos(a), math.sin(a)])
        ax.annotate(
            "", tip, origin, arrowprops=dict(arrowstyle="->", color=color, lw=1.6, ls=style)
        )
        ax.text(*(tip + 0.04 * length), f"{'xy'[k]}", color=color, fontsize=8)
    ax.text(origin[0] - 0.35 * length, origin[1] - 0.3 * length, label, color=color, fontsize=8)


def draw_robot_frames(
    path: str | Path,
    cfg: WorldConfig | None = None,
    door: tuple[float, float, float] = (1.6, 0.8, math.radians(60)),
) -> Path:
    """Draw the frames of a Navigator at `door` (x, y, yaw into the cabin, in map) around a
    `cfg` cabin (the metric world's by default) into the PNG `path`."""
    cfg = cfg or preset("metric")
    pose = DoorPose.of(door)
    plt = _pyplot(interactive=False)
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    for wall in robot_walls(cfg):
        xy = pose.points_to_map(np.asarray(wall))
        ax.plot(xy[:, 0], xy[:, 1], color="0.2", lw=3, solid_capstyle="butt")
    hd = cfg.door_width / 2
    line = pose.points_to_map(np.array([[-hd, 0.0], [hd, 0.0]]))
    ax.plot(line[:, 0], line[:, 1], color="tab:green", lw=1, ls="--")
    _axes(ax, (0.0, 0.0), 0.0, 0.5, "map", "k")
    ax.annotate(
        "",
        pose.points_to_map(np.array([0.0, 0.45])),
        (pose.x, pose.y),
        arrowprops=dict(arrowstyle="-|>", color="tab:green", lw=2),
    )
    ax.text(pose.x + 0.08, pose.y - 0.16, "door pose\n(x, y, yaw)", color="tab:green", fontsize=8)
    _axes(ax, pose.points_to_map(np.array([0.0, 1.0])), pose.rotation, 0.3, "cabin", "tab:blue")
    robot = pose.points_to_map(np.array([0.15, -0.6]))
    yaw = pose.yaw + 0.35
    from matplotlib.patches import Circle

    ax.add_patch(Circle(tuple(robot), cfg.robot_radius, fc="tab:orange", ec="k", alpha=0.6))
    _axes(ax, robot, yaw, 0.3, "base_link", "tab:red")
    person = pose.points_to_map(np.array([-0.35, 0.6]))
    ax.add_patch(Circle(tuple(person), cfg.human_radius, fc="0.8", ec="k"))
    vel = pose.vectors_to_map(np.array([0.3, 0.0]))
    ax.annotate(
        "", person + vel, person, arrowprops=dict(arrowstyle="->", color="tab:purple", lw=1.5)
    )
    ax.text(*(person + (0.05, 0.28)), "person (x, y, vx, vy, r)\nin map", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlim(-0.5, 3.6)
    ax.set_ylim(-0.5, 3.0)
    ax.set_title("Navigator frames (REP 103/105): metres, x forward, y left, yaw CCW", fontsize=9)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


if __name__ == "__main__":  # pragma: no cover
    print(f"wrote {draw_robot_frames(sys.argv[1] if len(sys.argv) > 1 else 'frames.png')}")
