"""The ORCA baselines: the robot as an ORCA agent, and the rule-based beep of industry."""

from __future__ import annotations

import numpy as np

from elevnav.policies.base import Decision
from elevnav.world.dynamics import STILL, World, WorldState
from elevnav.world.geometry import N_MOVES
from elevnav.world.orca import build_obstacles, compute_velocities


def decide(world: World, state: WorldState, velocity: np.ndarray, beep: np.ndarray) -> Decision:
    """The decision of a policy that wants `velocity` (B, 2): that velocity itself for a
    holonomic robot; for a unicycle, the move whose velocity from the robot's heading comes
    nearest to it (so the ORCA baselines and their demonstrations drive as a unicycle can)."""
    if world.cfg.kinematics == "holonomic":
        return Decision(velocity, beep, np.full(len(velocity), -1))
    b = len(velocity)
    moves = np.tile(np.arange(N_MOVES), b)
    reach, _ = world.motion(np.repeat(state.robot_heading, N_MOVES), moves)
    reach = reach.reshape(b, N_MOVES, 2)
    best = np.argmin(np.linalg.norm(reach - velocity[:, None], axis=-1), axis=1)
    return Decision(reach[np.arange(b), best], beep, best + N_MOVES * beep)


def _target(world: World) -> np.ndarray:
    """A point past the door: on its centre line, one robot radius past the goal line."""
    cfg = world.cfg
    return np.array([0.0, cfg.goal_y + cfg.goal_dir * cfg.robot_radius])


class OrcaPolicy:
    """The robot as an ORCA agent (RVO2-exact) that sees the humans and the walls and prefers
    to drive at v_pref toward a point inside the door; continuous velocity, never beeps.

    Humans count as ORCA agents whose preferred velocity is their current one, and everyone
    keeps the safety gap (radius + safety_space / 2), as the humans do among themselves.
    """

    name = "orca"

    def _velocity(self, world: World, state: WorldState) -> np.ndarray:
        cfg = world.cfg
        b, n = state.mask.shape
        pad = cfg.safety_space / 2
        pos = np.concatenate([state.robot_pos[:, None], state.human_pos], 1)
        vel = np.concatenate([state.robot_vel[:, None], state.human_vel], 1)
        to_goal = _target(world) - state.robot_pos
        dist = np.linalg.norm(to_goal, axis=1, keepdims=True)
        pref = vel.copy()
        pref[:, 0] = to_goal / np.maximum(dist, 1e-12) * cfg.robot_v_pref
        radii = np.concatenate([np.full((b, 1), cfg.robot_radius), state.human_radius], 1) + pad
        speeds = np.full((b, n + 1), cfg.human_max_speed)
        speeds[:, 0] = cfg.robot_v_pref
        mask = np.concatenate([np.ones((b, 1), bool), state.mask], 1)
        walls = build_obstacles(world.robot_walls)
        return compute_velocities(pos, vel, pref, radii, speeds, mask, walls, cfg.orca)[:, 0]

    def act(
        self, world: World, state: WorldState, rngs: list[np.random.Generator] | None = None
    ) -> Decision:
        """ORCA's velocity for every scene, no beep."""
        b = state.mask.shape[0]
        return decide(
            world, state, self._velocity(world, state).astype(np.float64), np.zeros(b, dtype=bool)
        )


class OrcaBeepPolicy(OrcaPolicy):
    """ORCA that beeps when its way is blocked, as robots in industry do: ORCA makes it crawl
    (below half of v_pref) while some human within hearing range stands ahead of it in the
    corridor its body sweeps along its heading (toward its goal while it stands), exactly the
    humans a beep moves under the `lateral` response. It keeps driving as ORCA says."""

    name = "orca-beep"
    crawl = 0.5
    """Speeds below this fraction of v_pref count as blocked."""

    def act(
        self, world: World, state: WorldState, rngs: list[np.random.Generator] | None = None
    ) -> Decision:
        """ORCA's velocity, beeping where it is blocked."""
        cfg = world.cfg
        velocity = self._velocity(world, state).astype(np.float64)
        speed = np.linalg.norm(velocity, axis=1, keepdims=True)
        standing = speed < STILL * cfg.robot_v_pref
        u = np.where(standing, [[0.0, cfg.goal_dir]], velocity / np.maximum(speed, 1e-12))
        normal = np.stack([-u[:, 1], u[:, 0]], 1)
        q = state.human_pos - state.robot_pos[:, None]
        in_way = (
            state.mask
            & (np.einsum("bnk,bk->bn", q, u) > 0)
            & (np.linalg.norm(q, axis=-1) <= cfg.hearing_range)
            & (
                np.abs(np.einsum("bnk,bk->bn", q, normal))
                < state.human_radius + cfg.robot_radius + cfg.clearance
            )
        )
        blocked = (speed[:, 0] < self.crawl * cfg.robot_v_pref) & in_way.any(1)
        return decide(world, state, velocity, blocked)
