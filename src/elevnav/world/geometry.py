"""Cabin geometry: walls, the robot's action set, and distances to segments."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba as nb
import numpy as np

if TYPE_CHECKING:
    from elevnav.world.config import WorldConfig

__all__ = [
    "N_MOVES",
    "STAY",
    "action_velocities",
    "unicycle_moves",
    "move_table",
    "MOVE_COLUMNS",
    "human_bounds",
    "landing_bounds",
    "human_walls",
    "robot_walls",
    "robot_position_problem",
    "point_segment_distance",
    "segment_distance",
]

N_MOVES = 17
"""16 headings and stay; with the beep, action a = move + 17 * beep."""
STAY = 16


def action_velocities(v_pref: float) -> np.ndarray:
    """(17, 2) velocity of each move: heading 2 pi k / 16 at v_pref (k = 4 is +y), then stay."""
    k = np.arange(16)
    theta = 2 * np.pi * k / 16
    vel = np.zeros((N_MOVES, 2))
    vel[:16, 0] = v_pref * np.cos(theta)
    vel[:16, 1] = v_pref * np.sin(theta)
    return vel


TURNS = 7
"""A unicycle's turn rates per speed: evenly from -max to +max, 0 (straight on) among them."""


def unicycle_moves(v_pref: float, turn_rate: float) -> np.ndarray:
    """(17, 2) (forward speed, turn rate) of each move of a unicycle (differential-drive)
    robot: moves 0-6 drive at v_pref turning at 7 rates evenly from -turn_rate (right) to
    +turn_rate (left), 3 straight on; 7-13 the same at v_pref / 2; 14 and 15 turn on the spot
    (right, left) at turn_rate; 16 stays. No move reverses. A step first turns by
    rate x time_step, then drives along the new heading (CrowdNav's unicycle)."""
    rates = np.linspace(-turn_rate, turn_rate, TURNS)
    moves = np.zeros((N_MOVES, 2))
    moves[:TURNS] = np.stack([np.full(TURNS, v_pref), rates], 1)
    moves[TURNS : 2 * TURNS] = np.stack([np.full(TURNS, v_pref / 2), rates], 1)
    moves[2 * TURNS] = (0.0, -turn_rate)
    moves[2 * TURNS + 1] = (0.0, turn_rate)
    return moves


MOVE_COLUMNS = {"holonomic": ("v_x", "v_y"), "unicycle": ("speed", "turn_rate")}
"""What the two columns of `move_table` hold, by kinematics."""


def move_table(cfg: WorldConfig) -> np.ndarray:
    """(17, 2) the robot's moves: velocities (v_x, v_y) for a holonomic robot, (speed, turn
    rate) for a unicycle; the columns are named by MOVE_COLUMNS."""
    if cfg.kinematics == "unicycle":
        return unicycle_moves(cfg.robot_v_pref, cfg.robot_turn_rate)
    return action_velocities(cfg.robot_v_pref)


def human_bounds(cfg: WorldConfig, gap: float = 0.0) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1): where a human's centre may be so that its body keeps `gap` from the
    cabin's walls and door line."""
    r = cfg.human_radius
    hx = cfg.cabin_width / 2
    return -hx + r + gap, hx - r - gap, r + gap, cfg.cabin_depth - r - gap


def landing_bounds(cfg: WorldConfig, gap: float = 0.0) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1): where the centre of a human waiting on the landing may be so that its
    body keeps `gap` from the door line and the landing's ends (as wide as the cabin,
    `hall_depth` deep)."""
    r = cfg.human_radius
    hx = cfg.cabin_width / 2
    return -hx + r + gap, hx - r - gap, -cfg.hall_depth + r + gap, -r - gap


def _corners(cfg: WorldConfig) -> tuple[float, float, float]:
    return cfg.cabin_width / 2, cfg.cabin_depth, cfg.door_width / 2


def human_walls(cfg: WorldConfig) -> np.ndarray:
    """(4, 2, 2) ORCA obstacles for humans: the side and back walls and the whole front line.

    The door line is closed for humans (people in the cabin do not step out of it); only the
    robot passes it.
    """
    hx, depth, _ = _corners(cfg)
    return np.array(
        [
            [[-hx, 0.0], [-hx, depth]],
            [[-hx, depth], [hx, depth]],
            [[hx, depth], [hx, 0.0]],
            [[hx, 0.0], [-hx, 0.0]],
        ]
    )


def cabin_outline(cfg: WorldConfig) -> np.ndarray:
    """(4, 2) the cabin's corners: the door line's ends, then the back wall's."""
    hx, depth, _ = _corners(cfg)
    return np.array([[-hx, 0.0], [hx, 0.0], [hx, depth], [-hx, depth]])


def robot_walls(cfg: WorldConfig) -> np.ndarray:
    """(M, 2, 2) wall segments the robot collides with: side and back walls, and the front wall
    beside the door (absent when the door spans the whole front)."""
    hx, depth, hd = _corners(cfg)
    walls = [
        [[-hx, 0.0], [-hx, depth]],
        [[-hx, depth], [hx, depth]],
        [[hx, depth], [hx, 0.0]],
    ]
    if hd < hx:
        walls += [[[hx, 0.0], [hd, 0.0]], [[-hd, 0.0], [-hx, 0.0]]]
    return np.array(walls, dtype=np.float64)


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def point_segment_distance(
    px: float, py: float, ax: float, ay: float, bx: float, by: float
) -> float:
    """Distance from point p to segment ab."""
    sx = bx - ax
    sy = by - ay
    den = sx * sx + sy * sy
    t = 0.0 if den == 0.0 else ((px - ax) * sx + (py - ay) * sy) / den
    t = min(1.0, max(0.0, t))
    dx = px - (ax + t * sx)
    dy = py - (ay + t * sy)
    return np.sqrt(dx * dx + dy * dy)


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def segment_distance(
    p0x: float, p0y: float, p1x: float, p1y: float, ax: float, ay: float, bx: float, by: float
) -> float:
    """Distance between segments p0p1 and ab (0 if they cross)."""
    d1 = (bx - ax) * (p0y - ay) - (by - ay) * (p0x - ax)
    d2 = (bx - ax) * (p1y - ay) - (by - ay) * (p1x - ax)
    d3 = (p1x - p0x) * (ay - p0y) - (p1y - p0y) * (ax - p0x)
    d4 = (p1x - p0x) * (by - p0y) - (p1y - p0y) * (bx - p0x)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return 0.0
    return min(
        min(
            point_segment_distance(p0x, p0y, ax, ay, bx, by),
            point_segment_distance(p1x, p1y, ax, ay, bx, by),
        ),
        min(
            point_segment_distance(ax, ay, p0x, p0y, p1x, p1y),
            point_segment_distance(bx, by, p0x, p0y, p1x, p1y),
        ),
    )


def robot_position_problem(cfg: WorldConfig, pos: tuple[float, float]) -> str | None:
    """Why the robot cannot stand at `pos` (None if it can): it must be on the floor (the
    landing or the cabin), clear of every wall, and not already past the goal line (the
    task's: `WorldConfig.goal_y`)."""
    x, y = float(pos[0]), float(pos[1])
    r = cfg.robot_radius
    hx = cfg.cabin_width / 2
    if not (np.isfinite(x) and np.isfinite(y)):
        return f"position {[x, y]} is not finite"
    if abs(x) + r > hx + 1e-9 or y - r < -cfg.hall_depth - 1e-9 or y + r > cfg.cabin_depth + 1e-9:
        return (
            f"position {[x, y]} puts the robot (radius {r}) off the floor "
            f"(x in [{-hx}, {hx}], y in [{-cfg.hall_depth}, {cfg.cabin_depth}])"
        )
    if cfg.past_goal(y):
        return f"position {[x, y]} is already past the goal line y = {cfg.goal_y}"
    for (ax, ay), (bx, by) in robot_walls(cfg):
        if point_segment_distance(x, y, ax, ay, bx, by) < r:
            return f"position {[x, y]} overlaps the wall {[[ax, ay], [bx, by]]}"
    return None
