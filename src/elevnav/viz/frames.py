"""One frame of an elevator scene, drawn with matplotlib (the Agg backend off-screen)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import WorldState
from elevnav.world.geometry import robot_walls

__all__ = ["FrameRenderer", "draw_cabin", "draw_robot", "draw_scene", "margin"]


def _pyplot(interactive: bool):
    try:
        import matplotlib
    except ImportError as err:  # pragma: no cover - matplotlib is a dependency
        raise ImportError('rendering needs matplotlib: pip install "elevnav"') from err
    if not interactive:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def draw_cabin(ax, cfg: WorldConfig) -> None:
    """The robot's walls (thick) and the door line (dashed green)."""
    for (x0, y0), (x1, y1) in robot_walls(cfg):
        ax.plot([x0, x1], [y0, y1], color="0.2", lw=3, solid_capstyle="butt")
    hd = cfg.door_width / 2
    ax.plot([-hd, hd], [0, 0], color="tab:green", lw=1, ls="--")


def draw_robot(
    ax, cfg: WorldConfig, position: np.ndarray, heading: float
) -> Callable[[np.ndarray, float], None]:
    """The robot's disc, and for a unicycle robot a line from its centre along its heading;
    returns a function that moves both to another position and heading."""
    from matplotlib.patches import Circle

    disc = ax.add_patch(Circle((0.0, 0.0), cfg.robot_radius, fc="tab:orange", ec="k", alpha=0.9))
    line = ax.plot([], [], color="k", lw=1.2)[0] if cfg.kinematics == "unicycle" else None

    def move(position: np.ndarray, heading: float) -> None:
        disc.center = (float(position[0]), float(position[1]))
        if line is not None:
            tip = position + cfg.robot_radius * np.array([np.cos(heading), np.sin(heading)])
            line.set_data([position[0], tip[0]], [position[1], tip[1]])

    move(position, heading)
    return move


def margin(cfg: WorldConfig) -> float:
    """Room left around the cabin in a figure (half a unit in the paper's 8-wide cabin)."""
    return cfg.cabin_width / 16


def view_bottom(cfg: WorldConfig, robot_y: np.ndarray, people_y: np.ndarray) -> float:
    """The lowest y a figure shows: a third of the landing, and below every robot and person
    place drawn (an exit's people may wait outside, its robot ends there)."""
    return min(
        -cfg.hall_depth / 1.5,
        float(np.min(robot_y)) - 1.5 * cfg.robot_radius,
        float(np.min(people_y, initial=0.0)) - 1.5 * cfg.human_radius,
    )


def draw_scene(
    ax, cfg: WorldConfig, state: WorldState, trail: np.ndarray, beeps: np.ndarray
) -> None:
    """Draw scene 0 of `state` on `ax`: walls, door, humans (with their goals), the robot, its
    path so far and the places it beeped (small red circles)."""
    from matplotlib.patches import Circle

    hx = cfg.cabin_width / 2
    draw_cabin(ax, cfg)
    for i in np.flatnonzero(state.mask[0]):
        p = state.human_pos[0, i]
        g = state.human_goal[0, i]
        ax.add_patch(Circle(p, state.human_radius[0, i], fc="#9ecae1", ec="#3182bd"))
        ax.text(p[0], p[1], str(i), ha="center", va="center", fontsize=8)
        if np.hypot(*(g - p)) > 1e-6:
            ax.plot([p[0], g[0]], [p[1], g[1]], color="#3182bd", lw=0.8, ls=":")
    if len(trail) > 1:
        ax.plot(trail[:, 0], trail[:, 1], color="tab:orange", lw=1.2)
    rp = state.robot_pos[0]
    draw_robot(ax, cfg, rp, float(state.robot_heading[0]))
    for b in beeps:
        ax.add_patch(Circle(b, 0.15 * cfg.robot_radius, fc="none", ec="red", lw=1.2))
    ax.axhline(cfg.goal_y, color="tab:green", lw=0.5, alpha=0.5)
    ax.set_xlim(-hx - 0.5 * cfg.robot_radius, hx + 0.5 * cfg.robot_radius)
    people_y = state.human_pos[0, state.mask[0], 1]
    ax.set_ylim(view_bottom(cfg, rp[1:], people_y), cfg.cabin_depth + 0.6 * margin(cfg))
    ax.set_aspect("equal")
    t = state.step[0] * cfg.time_step
    ax.set_title(f"t = {t:.2f} s", fontsize=9)


class FrameRenderer:
    """Draws frames into one reused figure; `draw` returns an (H, W, 3) uint8 array."""

    def __init__(self, cfg: WorldConfig, interactive: bool = False, dpi: int = 80):
        self.cfg = cfg
        self.interactive = interactive
        self._plt = _pyplot(interactive)
        self.fig, self.ax = self._plt.subplots(figsize=(4, 6), dpi=dpi)

    def draw(self, state: WorldState, trail: np.ndarray, beeps: np.ndarray) -> np.ndarray:
        """Redraw the figure for scene 0 of `state` and return its pixels."""
        self.ax.clear()
        draw_scene(self.ax, self.cfg, state, trail, beeps)
        self.fig.canvas.draw()
        frame = np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()
        if self.interactive:
            self._plt.pause(1 / 30)
        return frame

    def close(self) -> None:
        """Release the figure."""
        self._plt.close(self.fig)
