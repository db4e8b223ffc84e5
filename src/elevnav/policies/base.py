"""What every policy returns, and the interface it implements."""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from elevnav.world.dynamics import World, WorldState
from elevnav.world.geometry import N_MOVES


class Decision(NamedTuple):
    """Per scene: the robot's velocity (B, 2), whether it beeps (B,), and the discrete action
    index (B,), -1 for a continuous velocity."""

    velocity: np.ndarray
    beep: np.ndarray
    action: np.ndarray
    overridden: np.ndarray | None = None
    """(B,) whether the shield (or the beep gate) overrode the network's best action; None
    for a policy without either."""

    @staticmethod
    def of_actions(
        world: World,
        state: WorldState,
        actions: np.ndarray,
        overridden: np.ndarray | None = None,
    ) -> Decision:
        """The Decision of discrete actions (move + 17 x beep) in `world` from `state`."""
        velocity = world.motion(state.robot_heading, actions)[0]
        return Decision(velocity, actions >= N_MOVES, actions, overridden)


class Policy(Protocol):
    """A batched robot policy."""

    name: str

    def act(
        self, world: World, state: WorldState, rngs: list[np.random.Generator] | None = None
    ) -> Decision:
        """The decision for every scene of `state`; `rngs` (one per scene) for exploration."""
        ...
