"""elevnav's simulator as a robot's senses: a scene's robot and people in the map frame, and
a policy that drives the simulator through a `Navigator`'s own inputs."""

from __future__ import annotations

from typing import Any

import numpy as np

from elevnav.perception.tracker import PeopleTracker, tracker_preset
from elevnav.policies.base import Decision
from elevnav.robot.frames import DoorPose
from elevnav.robot.navigator import Navigator
from elevnav.robot.senses import LidarSenses, NoisySenses
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import World, WorldState
from elevnav.world.lidar import sensor_scale

__all__ = ["robot_inputs", "NavigatorPolicy", "sensed_policy"]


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
    Navigator's door, and a new entry (step 0) resets it. With `senses` the people are
    those its senses give (`LidarSenses`, `NoisySenses`; noise drawn from each episode's
    own seed)."""

    name = "navigator"

    def __init__(self, navigator: Navigator, senses: LidarSenses | NoisySenses | None = None):
        self.navigator = navigator
        self.senses = senses

    def act(
        self, world: World, state: WorldState, rngs: list[np.random.Generator] | None = None
    ) -> Decision:
        """The Navigator's action for the one scene of `state`."""
        if len(state.step) != 1:
            raise ValueError(f"a NavigatorPolicy drives one scene at a time, got {len(state.step)}")
        nav = self.navigator
        if state.step[0] == 0:
            nav.reset()
        inputs = robot_inputs(state, 0, nav.door, world.cfg.time_step)
        if self.senses is not None:
            if state.step[0] == 0:
                self.senses.reset(rngs[0].spawn(1)[0] if rngs else None)
            inputs["people"] = self.senses.people(state, 0, inputs["stamp"])
        cmd = nav.decide(**inputs)
        if cmd.action < 0:
            raise RuntimeError(f"the Navigator stopped ({cmd.status}) in a running episode")
        return Decision.of_actions(world, state, np.array([cmd.action]), np.array([cmd.shielded]))


def sensed_policy(
    model: str,
    cfg: WorldConfig,
    shield: bool = True,
    search: tuple[int, int | None] | None = None,
    shield_margin: float | None = None,
    crowd_model: str | None = None,
    sense: str = "lidar",
    crowds: tuple[tuple[str, ...], ...] = (),
    shield_hold: bool | None = None,
) -> NavigatorPolicy:
    """A NavigatorPolicy on model file `model` that senses the people of `cfg`'s scenes
    (`elevnav.robot.senses`): through the lidar, detector and tracker of `cfg`'s units
    (`lidar`), with noise on their positions (`noisy`, `noisy-tracked`) or as they are
    (`truth`); `crowds` are the Navigator's further crowd models."""
    depth, beam = search or (None, None)
    nav = Navigator.load(
        model,
        shield=shield,
        crowd_model=crowd_model,
        lookahead=depth,
        beam=beam,
        shield_margin=shield_margin,
        shield_hold=shield_hold,
        crowds=crowds,
    )
    if sense == "truth":
        return NavigatorPolicy(nav)
    if sense == "lidar":
        return NavigatorPolicy(nav, LidarSenses(cfg, nav.door))
    tracker = PeopleTracker(tracker_preset(sensor_scale(cfg))) if sense == "noisy-tracked" else None
    return NavigatorPolicy(nav, NoisySenses(cfg, nav.door, tracker=tracker))
