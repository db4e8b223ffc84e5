"""Is the way in blocked? A flood fill of the robot's free space while nobody moves.

A scene's door is *blocked* when no collision-free path takes the robot's centre from its
start to the goal (y >= goal_y) with every human standing where it is: only a beep (or
humans moving by themselves) can let it in. The free space is sampled on a grid of cells
`resolution` x robot_radius wide over the landing and the cabin; a cell is free when the
robot's disc there keeps clear of every human and every wall the robot collides with.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numba as nb
import numpy as np

from elevnav.world.config import WorldConfig
from elevnav.world.geometry import robot_walls
from elevnav.world.scenarios import Scenario, random_scenario

__all__ = ["door_blocked", "way_blocked", "ways_blocked", "way_clearances", "blocked_fraction"]


def _segment_distances(px: np.ndarray, py: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Distance of every point (px, py) to its nearest wall segment."""
    best = np.full(px.shape, np.inf)
    for (ax, ay), (bx, by) in walls:
        ex, ey = bx - ax, by - ay
        t = np.clip(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        best = np.minimum(best, np.hypot(px - ax - t * ex, py - ay - t * ey))
    return best


@lru_cache(maxsize=16)
def _grid(cfg: WorldConfig, resolution: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cells' x (X,) and y (Y,) centres and which cells (X, Y) keep the robot clear of
    every wall. The way in only: an exit's way out is not sampled (ValueError)."""
    if cfg.task != "entry":
        raise ValueError(
            f"elevnav.world.reach judges the way in; task = {cfg.task!r} has no flood fill "
            "(the beep gate and reward_beep_free are for entry)"
        )
    r = cfg.robot_radius
    h = resolution * r
    hx = cfg.cabin_width / 2
    xs = np.arange(-hx + r, hx - r + h / 2, h)
    ys = np.arange(-cfg.hall_depth, cfg.goal_y + 2 * h, h)  # a row past the goal line
    px, py = np.meshgrid(xs, ys, indexing="ij")
    free = _segment_distances(px, py, robot_walls(cfg)) >= r
    free.setflags(write=False)
    return xs, ys, free


@nb.njit(cache=True)
def _reaches(free: np.ndarray, i: int, j: int, goal_row: int) -> bool:
    """Whether the 4-connected free cells reached from cell (i, j) include one of row
    >= goal_row."""
    nx, ny = free.shape
    seen = np.zeros((nx, ny), np.bool_)
    stack = np.empty(nx * ny, np.int64)
    stack[0], top, seen[i, j] = i * ny + j, 1, True
    while top:
        top -= 1
        ci, cj = divmod(stack[top], ny)
        if cj >= goal_row:
            return True
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            a, b = ci + di, cj + dj
            if 0 <= a < nx and 0 <= b < ny and free[a, b] and not seen[a, b]:
                seen[a, b] = True
                stack[top] = a * ny + b
                top += 1
    return False


@nb.njit(cache=True)
def _blocked(walls_free, xs, ys, reach, goal_row, humans, present, robot, free):
    """`way_blocked` of one scene, `free` its scratch grid."""
    free[:] = walls_free
    h = xs[1] - xs[0] if len(xs) > 1 else 1.0
    for k in range(humans.shape[0]):  # cells farther than reach + a cell in x or y keep clear
        if not present[k]:
            continue
        x, y = humans[k, 0], humans[k, 1]
        i0, i1 = np.searchsorted(xs, x - reach - h), np.searchsorted(xs, x + reach + h)
        j0, j1 = np.searchsorted(ys, y - reach - h), np.searchsorted(ys, y + reach + h)
        for i in range(i0, i1):
            for j in range(j0, j1):
                if np.hypot(xs[i] - x, ys[j] - y) < reach:
                    free[i, j] = False
    i = np.argmin(np.abs(xs - robot[0]))
    j = np.argmin(np.abs(ys - robot[1]))
    return not free[i, j] or not _reaches(free, i, j, goal_row)


@nb.njit(cache=True)
def _blocked_scenes(walls_free, xs, ys, reach, goal_row, humans, present, robots, out):
    free = np.empty_like(walls_free)
    for b in range(humans.shape[0]):
        out[b] = _blocked(
            walls_free, xs, ys, reach, goal_row, humans[b], present[b], robots[b], free
        )


def ways_blocked(
    cfg: WorldConfig,
    human_pos: np.ndarray,
    mask: np.ndarray,
    robot_pos: np.ndarray,
    resolution: float = 0.05,
) -> np.ndarray:
    """(B,) whether no collision-free path leads the robot of each of B scenes in, at
    `robot_pos` (B, 2), while its humans at `human_pos` (B, N, 2) where `mask` (B, N) stand
    still (4-connected flood fill on cells `resolution` x robot_radius wide; each human
    clears only the cells within its reach of its own). One compiled call for the batch."""
    xs, ys, walls_free = _grid(cfg, resolution)
    goal_row = int(np.searchsorted(ys >= cfg.goal_y - 1e-9, True))  # the first such row
    out = np.empty(len(robot_pos), np.bool_)
    _blocked_scenes(
        walls_free,
        xs,
        ys,
        float(cfg.human_radius + cfg.robot_radius),
        goal_row,
        np.ascontiguousarray(human_pos, dtype=np.float64),
        np.ascontiguousarray(mask, dtype=np.bool_),
        np.ascontiguousarray(robot_pos, dtype=np.float64),
        out,
    )
    return out


def way_clearances(
    cfg: WorldConfig,
    human_pos: np.ndarray,
    mask: np.ndarray,
    robot_pos: np.ndarray,
    margins: tuple[float, ...],
) -> np.ndarray:
    """(B,) per scene (as `ways_blocked` takes them), the widest of 0 and the ascending
    `margins` with which the way in stays free with every human that much fatter (the robot
    keeping that much more from each person, walls as before); -1 where it is blocked."""
    out = np.full(len(robot_pos), -1.0)
    for margin in (0.0, *margins):
        fat = replace(cfg, human_radius=cfg.human_radius + margin)
        free = ~ways_blocked(fat, human_pos, mask, robot_pos)
        if not free.any():
            break  # no way is free with a wider margin either
        out[free] = margin
    return out


def way_blocked(
    cfg: WorldConfig, humans: np.ndarray, robot: np.ndarray, resolution: float = 0.05
) -> bool:
    """Whether no collision-free path leads a robot at `robot` (2,) in while the humans at
    `humans` (n, 2) stand still (`ways_blocked` of one scene)."""
    humans = np.asarray(humans, dtype=np.float64).reshape(1, -1, 2)
    present = np.ones(humans.shape[:2], np.bool_)
    return bool(ways_blocked(cfg, humans, present, np.asarray(robot)[None], resolution)[0])


def door_blocked(cfg: WorldConfig, scenario: Scenario, resolution: float = 0.05) -> bool:
    """Whether no collision-free path leads the robot in while every human stands still
    (4-connected flood fill on cells `resolution` x robot_radius wide)."""
    return way_blocked(cfg, scenario.humans, scenario.robot, resolution)


def blocked_fraction(cfg: WorldConfig, humans: int, cases: int, seed: int = 0) -> float:
    """The fraction of `cases` random scenes of `humans` humans (placed as `cfg` says,
    drawn from `seed`) whose door is blocked."""
    rng = np.random.default_rng(seed)
    return sum(door_blocked(cfg, random_scenario(cfg, humans, rng)) for _ in range(cases)) / cases
