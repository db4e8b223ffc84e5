"""What a value policy's lookahead assumes about the crowd: the simulator's hidden state, or
only what a robot observes.

The lookahead steps a `WorldState` through the world model. The simulator's state holds what
no robot knows: each person's goal, whether they heed a beep, a heard beep's pending response
and when it starts. A crowd model says what the lookahead puts there:

- `exact`: the simulator's goals (where each person means to stand), its draw of who heeds a
  beep, and any pending response to one.
- `observed`: constant velocity for a step (goal = p + v dt); everyone heeds a beep (where the
  model world's compliance is > 0); no pending response.
- `standing`: as `observed`, but each person means to stay where they stand (goal = p).

`observed` is what `elevnav.robot.Navigator` decides with: positions, velocities and radii
as observed, the robot's own pose, velocity and clock. ORCA then moves each person at their
observed velocity (capped at their top speed) while keeping them off each other and the walls.
"""

from __future__ import annotations

import numpy as np

from elevnav.world.dynamics import WorldState

__all__ = ["CROWD_MODELS", "observed_state"]

CROWD_MODELS = ("exact", "observed", "standing")
"""The crowd models a value policy's lookahead can use (see the module's table)."""


def observed_state(state: WorldState, model: str, dt: float, compliance: float = 1.0) -> WorldState:
    """`state` as the lookahead of crowd model `model` sees it: the robot's state, the humans'
    places, velocities, radii and presence kept, their hidden state replaced by the model's
    assumption (`exact` returns `state` itself)."""
    if model == "exact":
        return state
    if model not in CROWD_MODELS:
        raise ValueError(f"unknown crowd model {model!r}; choose one of {list(CROWD_MODELS)}")
    goal = state.human_pos + state.human_vel * dt if model == "observed" else state.human_pos
    return state._replace(
        human_goal=np.ascontiguousarray(goal),
        pending=np.zeros_like(state.pending),
        react_at=np.full_like(state.react_at, np.inf),
        complies=np.full_like(state.complies, compliance > 0.0),
    )
