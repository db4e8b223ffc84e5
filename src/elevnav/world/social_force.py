"""Social-force people (Helbing and Molnar 1995), a crowd the models were not trained in.

Helbing, D. and Molnar, P. (1995), "Social force model for pedestrian dynamics", Phys. Rev. E
51, 4282. Each person a accelerates towards its preferred velocity and is pushed by the others
and the walls:

    dv_a/dt = (v0_a - v_a) / tau  +  sum_b w(a, b) f_ab  +  sum_walls f_aW

- `f_ab = -grad V0 exp(-b_ab / sigma)`, b_ab the semi-minor axis of the ellipse through a
  whose foci are b and b's next position: 2 b_ab = sqrt((|r| + |r - y|)^2 - |y|^2) with
  r = r_a - r_b and y = v_b dt_step (people keep more room ahead of a walker than behind);
- `f_aW = -grad U0 exp(-d_aW / R)`, d_aW the distance to the wall;
- `w = 1` for what a sees (within 100 degrees of where it wants to go), `c = 0.5` behind.

The published parameters: tau = 0.5 s, V0 = 2.1 m^2/s^2, sigma = 0.3 m, dt_step = 2 s,
U0 = 10 m^2/s^2, R = 0.2 m, field of view 200 degrees, c = 0.5. Choices of ours, because our
people are discs and our world has its own units: distances are between the bodies (centre
distance less the radii), lengths are scaled by the world's metres (`units_per_metre`: V0 and
U0 by its square), the speed is capped at the world's `human_max_speed`, the preferred velocity
is the one ORCA is given (towards the goal, slowing to stop on it), and a world step is
integrated in SUBSTEPS explicit Euler steps. The robot is a person's neighbour only when
`robot_visible` (as with ORCA); it keeps its own velocity. People hearing a beep respond as
with ORCA: their goal moves, and the desired force walks them there.

In a crowded cabin this model does what it is known to do in dense crowds: people push each
other apart until the repulsion balances the pull back to their place, so a standing crowd
spreads out at the start of an episode.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["SUBSTEPS", "TAU", "V0", "SIGMA", "STEP_TIME", "U0", "R_WALL", "social_force_scene"]

TAU = 0.5
"""Relaxation time (s)."""
V0 = 2.1
"""Strength of the repulsion between people (m^2/s^2)."""
SIGMA = 0.3
"""Its range (m)."""
STEP_TIME = 2.0
"""The time over which a walker's next step shapes its ellipse (s)."""
U0 = 10.0
"""Strength of a wall's repulsion (m^2/s^2)."""
R_WALL = 0.2
"""Its range (m)."""
COS_VIEW = np.cos(np.deg2rad(100.0))
"""Half of the 200-degree field of view."""
BEHIND = 0.5
"""The weight of what a person does not see."""
SUBSTEPS = 5
"""Euler steps per world step."""
_TINY = 1e-9
_KERNEL = dict(cache=True, error_model="numpy", _nrt=False)


@nb.njit(**_KERNEL)
def _pair_force(rx, ry, yx, yy, sigma, v0, out):
    """-grad_r V0 exp(-b / sigma) for r = r_a - r_b (body to body) and b's step y: into
    out[0], out[1]."""
    nr = max(np.sqrt(rx * rx + ry * ry), _TINY)
    dx = rx - yx
    dy = ry - yy
    nd = max(np.sqrt(dx * dx + dy * dy), _TINY)
    ny2 = yx * yx + yy * yy
    s = nr + nd
    b = 0.5 * np.sqrt(max(s * s - ny2, _TINY))
    b = max(b, _TINY)
    # db/dr = (|r| + |r - y|) / (4 b) * (r / |r| + (r - y) / |r - y|)
    k = (v0 / sigma) * np.exp(-b / sigma) * s / (4.0 * b)
    out[0] = k * (rx / nr + dx / nd)
    out[1] = k * (ry / nr + dy / nd)


@nb.njit(**_KERNEL)
def social_force_scene(
    pos, vel, pref, radius, max_speed, present, n_people, bounds, dt, scale, work, new_vel
):
    """One world step of social-force people: agents 0..n_people-1 are people (kept inside
    `bounds`, the box their centres may be in, whose sides are the walls), any further agent
    (the robot) keeps its velocity. `work` is (n_agents, 8) scratch; writes each person's
    mean velocity over the step into `new_vel`. Every substep computes all forces from the
    same positions and velocities, then moves everyone."""
    n = pos.shape[0]
    h = dt / SUBSTEPS
    sigma = SIGMA * scale
    v0 = V0 * scale * scale
    u0 = U0 * scale * scale
    r_wall = R_WALL * scale
    f = work[0, 6:8]
    for i in range(n):
        work[i, 0] = pos[i, 0]
        work[i, 1] = pos[i, 1]
        work[i, 2] = vel[i, 0]
        work[i, 3] = vel[i, 1]
    for _ in range(SUBSTEPS):
        for i in range(n_people):
            if not present[i]:
                continue
            px, py = work[i, 0], work[i, 1]
            ax = (pref[i, 0] - work[i, 2]) / TAU
            ay = (pref[i, 1] - work[i, 3]) / TAU
            ex, ey = pref[i, 0], pref[i, 1]
            for j in range(n):
                if j == i or not present[j]:
                    continue
                cx = px - work[j, 0]
                cy = py - work[j, 1]
                dist = max(np.sqrt(cx * cx + cy * cy), _TINY)
                body = max(dist - radius[i] - radius[j], _TINY)
                # The body-to-body vector, from j to i.
                rx = cx * body / dist
                ry = cy * body / dist
                _pair_force(rx, ry, work[j, 2] * STEP_TIME, work[j, 3] * STEP_TIME, sigma, v0, f)
                w = 1.0
                if (ex != 0.0 or ey != 0.0) and -(ex * cx + ey * cy) < (
                    np.sqrt(ex * ex + ey * ey) * dist * COS_VIEW
                ):
                    w = BEHIND
                ax += w * f[0]
                ay += w * f[1]
            # Walls: the box's sides, at the body's distance from each.
            ax += u0 / r_wall * np.exp(-max(px - bounds[0], 0.0) / r_wall)
            ax -= u0 / r_wall * np.exp(-max(bounds[1] - px, 0.0) / r_wall)
            ay += u0 / r_wall * np.exp(-max(py - bounds[2], 0.0) / r_wall)
            ay -= u0 / r_wall * np.exp(-max(bounds[3] - py, 0.0) / r_wall)
            vx = work[i, 2] + h * ax
            vy = work[i, 3] + h * ay
            speed = np.sqrt(vx * vx + vy * vy)
            if speed > max_speed[i]:
                vx *= max_speed[i] / speed
                vy *= max_speed[i] / speed
            work[i, 4] = vx
            work[i, 5] = vy
        for i in range(n):
            if present[i] and i < n_people:
                work[i, 2] = work[i, 4]
                work[i, 3] = work[i, 5]
            if present[i]:
                nx = work[i, 0] + h * work[i, 2]
                ny = work[i, 1] + h * work[i, 3]
                if i < n_people:
                    nx = min(bounds[1], max(bounds[0], nx))
                    ny = min(bounds[3], max(bounds[2], ny))
                work[i, 0] = nx
                work[i, 1] = ny
    for i in range(n_people):
        if present[i]:
            new_vel[i, 0] = (work[i, 0] - pos[i, 0]) / dt
            new_vel[i, 1] = (work[i, 1] - pos[i, 1]) / dt
        else:
            new_vel[i, 0] = 0.0
            new_vel[i, 1] = 0.0
