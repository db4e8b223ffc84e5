"""Is the way in blocked? A flood fill of the robot's free space while nobody moves.

A scene's door is *blocked* when no collision-free path takes the robot's centre from its
start to the goal (y >= goal_y) with every human standing where it is: only a beep (or
humans moving by themselves) can let it in. The free space is sampled on a grid of cells
`resolution` x robot_radius wide over the landing and the cabin; a cell is free when the
robot's disc there keeps clear of every human and every wall the robot collides with.
"""

from __future__ import annotations

import numpy as np

from elevnav.world.config import WorldConfig
from elevnav.world.geometry import robot_walls
from elevnav.world.scenarios import Scenario, random_scenario

__all__ = ["door_blocked", "blocked_fraction"]


def _segment_distances(px: np.ndarray, py: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Distance of every point (px, py) to its nearest wall segment."""
    best = np.full(px.shape, np.inf)
    for (ax, ay), (bx, by) in walls:
        ex, ey = bx - ax, by - ay
        t = np.clip(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        best = np.minimum(best, np.hypot(px - ax - t * ex, py - ay - t * ey))
    return best


def door_blocked(cfg: WorldConfig, scenario: Scenario, resolution: float = 0.05) -> bool:
    """Whether no collision-free path leads the robot in while every human stands still
    (4-connected flood fill on cells `resolution` x robot_radius wide)."""
    r = cfg.robot_radius
    h = resolution * r
    hx = cfg.cabin_width / 2
    xs = np.arange(-hx + r, hx - r + h / 2, h)
    ys = np.arange(-cfg.hall_depth, cfg.goal_y + 2 * h, h)  # a row past the goal line
    px, py = np.meshgrid(xs, ys, indexing="ij")
    free = _segment_distances(px, py, robot_walls(cfg)) >= r
    for x, y in scenario.humans:
        free &= np.hypot(px - x, py - y) >= cfg.human_radius + r
    i = int(np.argmin(np.abs(xs - scenario.robot[0])))
    j = int(np.argmin(np.abs(ys - scenario.robot[1])))
    if not free[i, j]:
        return True
    reach = np.zeros_like(free)
    reach[i, j] = True
    while True:
        grown = reach.copy()
        grown[1:] |= reach[:-1]
        grown[:-1] |= reach[1:]
        grown[:, 1:] |= reach[:, :-1]
        grown[:, :-1] |= reach[:, 1:]
        grown &= free
        if np.array_equal(grown, reach):
            return not bool(reach[:, ys >= cfg.goal_y - 1e-9].any())
        reach = grown


def blocked_fraction(cfg: WorldConfig, humans: int, cases: int, seed: int = 0) -> float:
    """The fraction of `cases` random scenes of `humans` humans (placed as `cfg` says,
    drawn from `seed`) whose door is blocked."""
    rng = np.random.default_rng(seed)
    return sum(door_blocked(cfg, random_scenario(cfg, humans, rng)) for _ in range(cases)) / cases
