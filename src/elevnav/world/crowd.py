"""Humans: how they respond to the robot's beep, and how ORCA moves them.

A response model answers one question for each human that hears a beep: where does it want to
go, or which way is it pushed. The models are these three, written into the compiled world
step and selected by their code (`response_code`); a new model is a new branch there:

- `none`: beeps do nothing.
- `lateral` (default, SPEC.md): a human ahead of the robot, within hearing range and inside the
  robot's swept corridor steps sideways, perpendicular to the robot's heading, far enough to
  clear the corridor (plus `clearance`); ORCA then walks it there, keeping humans apart and off
  the walls, and it keeps that goal.
- `radial` (L2B, Nishimura and Yonetani 2020): every human within hearing range gets a unit
  velocity push straight away from the robot for one step, added after ORCA; it then stays
  where it was pushed.

For every model, each human decides once per episode whether it heeds beeps (probability
`compliance`) and responds `reaction_delay` seconds after the beep; a beep heard while its
response is still on the way does not restart it.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["RESPONSES", "response_code", "NONE", "LATERAL", "RADIAL"]

RESPONSES = ("none", "lateral", "radial")
"""The response models by code: `response_code(name)` is the index."""
NONE, LATERAL, RADIAL = 0, 1, 2


def response_code(name: str) -> int:
    """The compiled-step code of a response model."""
    if name not in RESPONSES:
        raise ValueError(f"unknown response model {name!r}; known: {list(RESPONSES)}")
    return RESPONSES.index(name)


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def beep_response(
    model, hx, hy, radius, rx, ry, robot_radius, ux, uy, hearing, clearance, bounds, target
):
    """What human (hx, hy) does on hearing a beep from the robot at (rx, ry) heading (ux, uy).

    Writes into `target` the human's new goal (`lateral`) or its push direction (`radial`) and
    returns True, or returns False if the human does not respond. `bounds` is the box
    [x0, x1, y0, y1] the human's centre must stay in.
    """
    qx = hx - rx
    qy = hy - ry
    dist = np.sqrt(qx * qx + qy * qy)
    if model not in (LATERAL, RADIAL) or dist > hearing:
        return False
    if model == RADIAL:
        if dist == 0.0:
            return False
        target[0] = qx / dist
        target[1] = qy / dist
        return True
    nx = -uy
    ny = ux
    ahead = qx * ux + qy * uy
    lateral = qx * nx + qy * ny
    reach = radius + robot_radius + clearance
    if ahead <= 0.0 or abs(lateral) >= reach:
        return False
    if lateral > 0.0:
        side = 1.0
    elif lateral < 0.0:
        side = -1.0
    else:  # dead ahead: step to the side with more room, toward the cabin's centre line
        cx = 0.5 * (bounds[0] + bounds[1])
        cy = 0.5 * (bounds[2] + bounds[3])
        side = 1.0 if nx * (cx - hx) + ny * (cy - hy) >= 0.0 else -1.0
    step = side * (reach - abs(lateral))
    target[0] = min(bounds[1], max(bounds[0], hx + step * nx))
    target[1] = min(bounds[3], max(bounds[2], hy + step * ny))
    return True
