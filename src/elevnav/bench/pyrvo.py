"""The reference ORCA: RVO2's own C++ through pyrvo, driven from Python one scene at a time.

This is what `elevnav.world.orca.compute_velocities` is checked against (tests) and compared with
(`elevnav bench`). pyrvo is a test-only dependency: `pip install --no-deps pyrvo==0.4.3`.
"""

from __future__ import annotations

import numpy as np

from elevnav.world.orca import OrcaParams

__all__ = ["PyrvoScenes", "import_pyrvo"]


def import_pyrvo():
    """Import pyrvo, or explain how to install it."""
    try:
        import pyrvo
    except ImportError as err:  # pragma: no cover - depends on the machine
        raise ImportError(
            "the ORCA reference needs pyrvo: pip install --no-deps pyrvo==0.4.3"
        ) from err
    return pyrvo


class PyrvoScenes:
    """One pyrvo simulator per scene, built once and reused: agents get their radius and max
    speed here; each call sets every agent's position, velocity and preferred velocity, steps,
    and reads the new velocities."""

    def __init__(
        self,
        n_scenes: int,
        n_agents: int,
        walls: np.ndarray,
        params: OrcaParams,
        radii: np.ndarray,
        max_speeds: np.ndarray,
    ):
        pyrvo = import_pyrvo()
        self._sims: list = []
        radii = np.broadcast_to(radii, (n_scenes, n_agents))
        max_speeds = np.broadcast_to(max_speeds, (n_scenes, n_agents))
        for s in range(n_scenes):
            sim = pyrvo.RVOSimulator(
                params.time_step,
                params.neighbor_dist,
                params.max_neighbors,
                params.time_horizon,
                params.time_horizon_obst,
                1.0,
                1.0,
            )
            for i in range(n_agents):
                sim.add_agent((0.0, 0.0))
                sim.set_agent_radius(i, float(radii[s, i]))
                sim.set_agent_max_speed(i, float(max_speeds[s, i]))
            for a, b in np.asarray(walls, dtype=np.float64):
                sim.add_obstacle([tuple(a), tuple(b)])
            sim.process_obstacles()
            self._sims.append(sim)
        self.n_agents = n_agents

    def compute_velocities(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        pref_velocities: np.ndarray,
    ) -> np.ndarray:
        """New velocities (B, N, 2) as float32, every agent present."""
        out = np.empty(positions.shape, dtype=np.float32)
        for b, sim in enumerate(self._sims[: positions.shape[0]]):
            for i in range(self.n_agents):
                sim.set_agent_position(i, (float(positions[b, i, 0]), float(positions[b, i, 1])))
                sim.set_agent_velocity(i, (float(velocities[b, i, 0]), float(velocities[b, i, 1])))
                sim.set_agent_pref_velocity(
                    i, (float(pref_velocities[b, i, 0]), float(pref_velocities[b, i, 1]))
                )
            sim.do_step()
            for i in range(self.n_agents):
                v = sim.get_agent_velocity(i)
                out[b, i, 0] = v.x
                out[b, i, 1] = v.y
        return out
