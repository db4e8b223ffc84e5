"""elevnav's simulator as a robot's senses: a scene's robot and people in the map frame, and
a policy that drives the simulator through a `Navigator`'s own inputs."""

from __future__ import annotations

from typing import Any

import numpy as np

from elevnav.policies.base import Decision
from elevnav.robot.frames import DoorPose
from elevnav.robot.navigator import Navigator
from elevnav.world.dynamics import World, WorldState

__all__ = ["robot_inputs", "NavigatorPolicy"]


def robot_inputs(state: WorldState, b: int, door: DoorPose, dt: float) -> dict[str, Any]:
    """`Navigator.decide`'s inputs (pose, velocity, people, stamp) of scene `b` of `state` in
    the map frame of `door`: every person present as (x, y, vx, vy, radius), the time step x dt."""
    m = state.mask[b]
    people = np.concatenate(
        [
            door.points_to_map(state.human_pos[b][m]),
            door.vectors_to_map(state.human_vel[b][m]),
            state.human_radius[b][m][:, None],
        ],
        axis=1,
    )
    xy = door.points_to_map(state.robot_pos[b])
    return dict(
        pose=(float(xy[0]), float(xy[1]), door.yaw_to_map(float(state.robot_heading[b]))),
        velocity=door.vectors_to_map(state.robot_vel[b]),
        people=people,
        stamp=float(state.step[b]) * dt,
    )


class NavigatorPolicy:
    """A batched policy of one scene at a time (`num_envs = 1`) that decides through a
    Navigator: the simulator's scene becomes the robot's inputs in the map frame of the
    Navigator's door, and a new entry (step 0) resets it."""

    name = "navigator"

    def __init__(self, navigator: Navigator):
        self.navigator = navigator

    def act(
        self, world: World, state: WorldState, rngs: list[np.random.Generator] | None = None
    ) -> Decision:
        """The Navigator's action for the one scene of `state`."""
        if len(state.step) != 1:
            raise ValueError(f"a NavigatorPolicy drives one scene at a time, got {len(state.step)}")
        nav = self.navigator
        if state.step[0] == 0:
            nav.reset()
        cmd = nav.decide(**robot_inputs(state, 0, nav.door, world.cfg.time_step))
        if cmd.action < 0:
            raise RuntimeError(f"the Navigator stopped ({cmd.status}) in a running episode")
        return Decision.of_actions(world, state, np.array([cmd.action]))
