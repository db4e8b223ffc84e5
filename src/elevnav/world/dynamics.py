"""The world's dynamics: one pure, compiled, batched step shared by every caller.

`World.step` advances B elevator scenes by one time step (the robot's move, its beep, the
humans' response and ORCA, the episode event and the reward table of SPEC.md); the single and
the vector environment both call it, and `World.lookahead` calls the same compiled pieces for
every candidate action of every scene at once (one call per decision). Nothing here keeps
state between calls: a `WorldState` goes in, a new one comes out.
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import numba as nb
import numpy as np

from elevnav.world.config import WorldConfig
from elevnav.world.crowd import RADIAL, beep_response, response_code
from elevnav.world.geometry import (
    MOVE_COLUMNS,
    N_MOVES,
    human_bounds,
    human_walls,
    move_table,
    point_segment_distance,
    robot_walls,
    segment_distance,
)
from elevnav.world.orca import ObstacleSet, build_obstacles, solve_scene, workspace
from elevnav.world.scenarios import Scenario

__all__ = [
    "EVENTS",
    "COLLISION_CAUSES",
    "TERMS",
    "ROBOT_FEATURES",
    "HUMAN_FEATURES",
    "HEADING_FEATURES",
    "robot_features",
    "World",
    "WorldState",
    "StepOutcome",
    "Observation",
    "Lookahead",
    "episode_end",
]

RUNNING, SUCCESS, COLLISION, TIMEOUT = 0, 1, 2, 3
EVENTS = ("running", "success", "collision", "timeout")
"""Event names by code: what ended the step's episode, or `running`."""
COLLISION_CAUSES = ("last_step", "wall", "robot", "human")
"""What `World.collision_cause` can name: in the time limit's step, a wall, the robot drove
in, a human walked in."""
TERMS = ("collision", "timeout", "success", "stay", "discomfort", "step", "beep")
"""Reward terms by column of `StepOutcome.terms`; the reward is their sum."""
ROBOT_FEATURES = ("d_g", "v_x", "v_y", "v_pref", "r", "offset_x", "door_half_width")
"""The robot's features (a holonomic robot's); a unicycle's add HEADING_FEATURES."""
HEADING_FEATURES = ("cos_heading", "sin_heading")


def robot_features(cfg: WorldConfig) -> tuple[str, ...]:
    """The robot's observed features in `cfg`'s world: ROBOT_FEATURES, and for a unicycle
    robot its heading (cos, sin), which its velocity does not give while it stands."""
    return ROBOT_FEATURES + (HEADING_FEATURES if cfg.kinematics == "unicycle" else ())


HUMAN_FEATURES = ("p_x", "p_y", "v_x", "v_y", "r_i", "d_i", "r_i + r")


def episode_end(event: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gymnasium's (terminated, truncated) of event codes: success or collision; timeout."""
    event = np.asarray(event)
    return (event == SUCCESS) | (event == COLLISION), event == TIMEOUT


# Indices into the parameter vector the compiled code reads.
(
    DT,
    T_LIMIT,
    GOAL_Y,
    ROBOT_R,
    V_PREF,
    H_SPEED,
    ORCA_PAD,
    HEARING,
    CLEARANCE,
    DELAY,
    R_COLL,
    R_TIMEOUT,
    R_SUCC,
    R_SUCC_T,
    DISC_D,
    DISC_BASE,
    DISC_SLOPE,
    R_STEP,
    R_BEEP,
    NB_DIST,
    TH,
    TH_OBST,
    BX0,
    BX1,
    BY0,
    BY1,
    MAX_NB,
    MODEL,
    VISIBLE,
    DOOR_HALF,
    YIELD_TH_OBST,
    KIN,
    N_PARAMS,
) = range(33)
HOLONOMIC, UNICYCLE = 0, 1
"""Codes of WorldConfig.kinematics in the parameter vector."""
TIME_EPS = 1e-9
STILL = 0.01
"""Below this fraction of v_pref the robot counts as standing for the beep's heading."""


class WorldState(NamedTuple):
    """B scenes of up to N humans (absent humans have mask False)."""

    robot_pos: np.ndarray  # (B, 2)
    robot_vel: np.ndarray  # (B, 2) the velocity of the last step
    robot_heading: np.ndarray  # (B,) rad from +x: a unicycle's heading; a holonomic
    # robot's is the direction of its last move (its start heading until it moves)
    step: np.ndarray  # (B,) int64 steps taken; t = step * time_step
    human_pos: np.ndarray  # (B, N, 2)
    human_vel: np.ndarray  # (B, N, 2) the velocity of the last step
    human_goal: np.ndarray  # (B, N, 2)
    human_radius: np.ndarray  # (B, N)
    mask: np.ndarray  # (B, N) bool
    pending: np.ndarray  # (B, N, 2) a heard beep's goal or push, active from react_at
    react_at: np.ndarray  # (B, N) when a pending response starts (inf: none; -inf: none,
    # and it has responded to a beep, so it yields: ORCA's yield_time_horizon_obst)
    complies: np.ndarray  # (B, N) bool: heeds beeps this episode

    def take(self, index: np.ndarray | slice) -> WorldState:
        """The scenes at `index` (a new state)."""
        return WorldState(*(np.ascontiguousarray(a[index]) for a in self))

    def put(self, index, other: WorldState, source=slice(None)) -> None:
        """Overwrite the scenes at `index` with `other`'s scenes at `source`, in place."""
        for mine, theirs in zip(self, other):
            mine[index] = theirs[source]


class StepOutcome(NamedTuple):
    """Per scene: reward, event code (see EVENTS), reward terms (B, 7), d_t, whether it beeped."""

    reward: np.ndarray
    event: np.ndarray
    terms: np.ndarray
    d_t: np.ndarray
    beeped: np.ndarray


class Observation(NamedTuple):
    """Robot features (..., 7, or 9 for a unicycle: `robot_features`), human features
    (..., N, 7) relative to the robot, mask (..., N)."""

    robot: np.ndarray
    humans: np.ndarray
    mask: np.ndarray


class Lookahead(NamedTuple):
    """For B scenes and A actions: next observations (B, A, ...), reward, event and d_t (B, A)."""

    robot: np.ndarray
    humans: np.ndarray
    mask: np.ndarray
    reward: np.ndarray
    event: np.ndarray
    d_t: np.ndarray


# ---------------------------------------------------------------------------------------------
# Compiled pieces. `_KERNEL` functions allocate nothing: scratch comes from `_Scratch`.

_KERNEL = dict(cache=True, error_model="numpy", _nrt=False)


@nb.njit(**_KERNEL)
def _crowd_step(
    k,
    hp,
    hv,
    hg,
    hr,
    hm,
    pend,
    react,
    comp,
    rp,
    vx,
    vy,
    beep,
    P,
    opoint,
    odir,
    onext,
    oprev,
    oconvex,
    node_edge,
    node_left,
    node_right,
    out_hp,
    out_hv,
    out_hg,
    out_pend,
    out_react,
    apos,
    avel,
    apref,
    arad,
    amax,
    amask,
    ayield,
    anew,
    push,
    target,
    bounds,
    fbuf,
    ibuf,
):
    """Move one scene's humans through one step while the robot drives at (vx, vy)."""
    n = hm.shape[0]
    dt = P[DT]
    t = k * dt
    model = int(P[MODEL])
    for i in range(n):
        out_hg[i, 0] = hg[i, 0]
        out_hg[i, 1] = hg[i, 1]
        out_pend[i, 0] = pend[i, 0]
        out_pend[i, 1] = pend[i, 1]
        out_react[i] = react[i]
        push[i, 0] = 0.0
        push[i, 1] = 0.0
    if beep:
        # The heading of the robot's velocity; a robot that (nearly) stands still faces the
        # door (+y), so a creeping ORCA robot does not beep along a random direction.
        speed = np.sqrt(vx * vx + vy * vy)
        moving = speed > STILL * P[V_PREF]
        ux = vx / speed if moving else 0.0
        uy = vy / speed if moving else 1.0
        for i in range(n):
            if (
                hm[i]
                and comp[i]
                and beep_response(
                    model,
                    hp[i, 0],
                    hp[i, 1],
                    hr[i],
                    rp[0],
                    rp[1],
                    P[ROBOT_R],
                    ux,
                    uy,
                    P[HEARING],
                    P[CLEARANCE],
                    bounds,
                    target,
                )
            ):
                out_pend[i, 0] = target[0]
                out_pend[i, 1] = target[1]
                out_react[i] = t + P[DELAY]
    for i in range(n):
        if hm[i] and -np.inf < out_react[i] <= t + TIME_EPS:
            if model == RADIAL:
                push[i, 0] = out_pend[i, 0]
                push[i, 1] = out_pend[i, 1]
            else:
                out_hg[i, 0] = out_pend[i, 0]
                out_hg[i, 1] = out_pend[i, 1]
            out_react[i] = -np.inf  # responded: no response pending, and it yields
    vmax = P[H_SPEED]
    for i in range(n):
        apos[i, 0] = hp[i, 0]
        apos[i, 1] = hp[i, 1]
        avel[i, 0] = hv[i, 0]
        avel[i, 1] = hv[i, 1]
        px = (out_hg[i, 0] - hp[i, 0]) / dt
        py = (out_hg[i, 1] - hp[i, 1]) / dt
        norm = np.sqrt(px * px + py * py)
        if norm > vmax:
            px *= vmax / norm
            py *= vmax / norm
        apref[i, 0] = px
        apref[i, 1] = py
        arad[i] = hr[i] + P[ORCA_PAD]
        amax[i] = vmax
        amask[i] = hm[i]
        ayield[i] = out_react[i] == -np.inf
    # The robot is agent n: present only when humans can see it; it keeps its own velocity.
    apos[n, 0] = rp[0]
    apos[n, 1] = rp[1]
    avel[n, 0] = vx
    avel[n, 1] = vy
    apref[n, 0] = vx
    apref[n, 1] = vy
    arad[n] = P[ROBOT_R] + P[ORCA_PAD]
    amax[n] = P[V_PREF]
    amask[n] = P[VISIBLE] != 0.0
    ayield[n] = False
    solve_scene(
        apos,
        avel,
        apref,
        arad,
        amax,
        amask,
        anew,
        dt,
        P[NB_DIST],
        int(P[MAX_NB]),
        P[TH],
        P[TH_OBST],
        ayield,
        P[YIELD_TH_OBST],
        opoint,
        odir,
        onext,
        oprev,
        oconvex,
        node_edge,
        node_left,
        node_right,
        fbuf,
        ibuf,
    )
    for i in range(n):
        if not hm[i]:
            out_hp[i, 0] = hp[i, 0]
            out_hp[i, 1] = hp[i, 1]
            out_hv[i, 0] = 0.0
            out_hv[i, 1] = 0.0
            continue
        _integrate(i, hp, anew, push, dt, bounds, out_hp, out_hv)
    # A push (radial model) comes on top of ORCA, so it could walk a human into another: such
    # a push is dropped. A pushed human stays where it ends up.
    for i in range(n):
        if hm[i] and (push[i, 0] != 0.0 or push[i, 1] != 0.0):
            for j in range(n):
                if j != i and hm[j]:
                    dx = out_hp[i, 0] - out_hp[j, 0]
                    dy = out_hp[i, 1] - out_hp[j, 1]
                    if dx * dx + dy * dy < (hr[i] + hr[j]) ** 2:
                        push[i, 0] = 0.0
                        push[i, 1] = 0.0
                        _integrate(i, hp, anew, push, dt, bounds, out_hp, out_hv)
                        break
            out_hg[i, 0] = out_hp[i, 0]
            out_hg[i, 1] = out_hp[i, 1]


@nb.njit(**_KERNEL)
def _motion(kin, m0, m1, heading, dt):
    """The robot's velocity and new heading for move (m0, m1) of the move table: a holonomic
    robot drives at velocity (m0, m1) and faces where it moves; a unicycle first turns by
    m1 x dt, then drives at speed m0 along its new heading (kept in [-pi, pi))."""
    if kin == UNICYCLE:
        h = heading + m1 * dt
        h = (h + np.pi) % (2.0 * np.pi) - np.pi
        return m0 * np.cos(h), m0 * np.sin(h), h
    if m0 == 0.0 and m1 == 0.0:
        return m0, m1, heading
    return m0, m1, np.arctan2(m1, m0)


@nb.njit(**_KERNEL)
def _motions(kin, table, index, heading, dt, out_vel, out_heading):
    """`_motion` of row index[b] of `table` (B rows, or one per scene where index < 0)."""
    for b in range(heading.shape[0]):
        row = index[b] if index[b] >= 0 else b
        out_vel[b, 0], out_vel[b, 1], out_heading[b] = _motion(
            kin, table[row, 0], table[row, 1], heading[b], dt
        )


@nb.njit(**_KERNEL)
def _integrate(i, hp, anew, push, dt, bounds, out_hp, out_hv):
    """Human i's new velocity (ORCA's plus any push) and position, kept inside the cabin."""
    nvx = np.float64(anew[i, 0]) + push[i, 0]
    nvy = np.float64(anew[i, 1]) + push[i, 1]
    out_hv[i, 0] = nvx
    out_hv[i, 1] = nvy
    out_hp[i, 0] = min(bounds[1], max(bounds[0], hp[i, 0] + nvx * dt))
    out_hp[i, 1] = min(bounds[3], max(bounds[2], hp[i, 1] + nvy * dt))


@nb.njit(**_KERNEL)
def _robot_outcome(k, rp, vx, vy, beep, hp0, hp1, hr, hm, P, rwalls, out_rp, out_rv, terms):
    """The robot's move, the step's event and reward terms; returns (reward, event, d_t)."""
    dt = P[DT]
    r = P[ROBOT_R]
    nx = rp[0] + vx * dt
    ny = rp[1] + vy * dt
    out_rp[0] = nx
    out_rp[1] = ny
    out_rv[0] = vx
    out_rv[1] = vy
    d_t = np.inf
    for i in range(hm.shape[0]):
        if not hm[i]:
            continue
        # Closest approach of the two straight-line motions during the step.
        d0x = hp0[i, 0] - rp[0]
        d0y = hp0[i, 1] - rp[1]
        ex = (hp1[i, 0] - nx) - d0x
        ey = (hp1[i, 1] - ny) - d0y
        ee = ex * ex + ey * ey
        s = 0.0 if ee == 0.0 else min(1.0, max(0.0, -(d0x * ex + d0y * ey) / ee))
        cx = d0x + s * ex
        cy = d0y + s * ey
        gap = np.sqrt(cx * cx + cy * cy) - hr[i] - r
        d_t = min(d_t, gap)
    hit_wall = False
    for w in range(rwalls.shape[0]):
        if (
            segment_distance(
                rp[0],
                rp[1],
                nx,
                ny,
                rwalls[w, 0, 0],
                rwalls[w, 0, 1],
                rwalls[w, 1, 0],
                rwalls[w, 1, 1],
            )
            < r
        ):
            hit_wall = True
    for j in range(terms.shape[0]):
        terms[j] = 0.0
    t_next = (k + 1) * dt
    if d_t < 0.0 or hit_wall:
        event = COLLISION
        terms[0] = P[R_COLL]
    elif t_next >= P[T_LIMIT] - TIME_EPS:
        event = TIMEOUT
        terms[1] = P[R_TIMEOUT]
    elif ny >= P[GOAL_Y]:
        event = SUCCESS
        terms[2] = P[R_SUCC] + (P[T_LIMIT] - t_next) * P[R_SUCC_T]
    elif vx == 0.0 and vy == 0.0:  # stay
        event = RUNNING
        terms[3] = 0.0
    elif d_t < P[DISC_D]:
        event = RUNNING
        terms[4] = P[DISC_BASE] + d_t * P[DISC_SLOPE]
    else:
        event = RUNNING
        terms[5] = P[R_STEP]
    if beep:
        terms[6] = P[R_BEEP]
    reward = 0.0
    for j in range(terms.shape[0]):
        reward += terms[j]
    return reward, event, d_t


@nb.njit(**_KERNEL)
def _step_scenes(
    rp,
    rv,
    rh,
    steps,
    hp,
    hv,
    hg,
    hr,
    hm,
    pend,
    react,
    comp,
    vel,
    beeps,
    heads,
    P,
    rwalls,
    opoint,
    odir,
    onext,
    oprev,
    oconvex,
    node_edge,
    node_left,
    node_right,
    o_rp,
    o_rv,
    o_rh,
    o_steps,
    o_hp,
    o_hv,
    o_hg,
    o_hr,
    o_hm,
    o_pend,
    o_react,
    o_comp,
    reward,
    event,
    terms,
    d_t,
    beeped,
    apos,
    avel,
    apref,
    arad,
    amax,
    amask,
    ayield,
    anew,
    push,
    target,
    bounds,
    fbuf,
    ibuf,
):
    for b in range(vel.shape[0]):
        beep = beeps[b]
        vx = vel[b, 0]
        vy = vel[b, 1]
        _crowd_step(
            steps[b],
            hp[b],
            hv[b],
            hg[b],
            hr[b],
            hm[b],
            pend[b],
            react[b],
            comp[b],
            rp[b],
            vx,
            vy,
            beep,
            P,
            opoint,
            odir,
            onext,
            oprev,
            oconvex,
            node_edge,
            node_left,
            node_right,
            o_hp[b],
            o_hv[b],
            o_hg[b],
            o_pend[b],
            o_react[b],
            apos,
            avel,
            apref,
            arad,
            amax,
            amask,
            ayield,
            anew,
            push,
            target,
            bounds,
            fbuf,
            ibuf,
        )
        reward[b], event[b], d_t[b] = _robot_outcome(
            steps[b],
            rp[b],
            vx,
            vy,
            beep,
            hp[b],
            o_hp[b],
            hr[b],
            hm[b],
            P,
            rwalls,
            o_rp[b],
            o_rv[b],
            terms[b],
        )
        beeped[b] = beep
        o_rh[b] = heads[b]
        o_steps[b] = steps[b] + 1
        for i in range(hm.shape[1]):
            o_hr[b, i] = hr[b, i]
            o_hm[b, i] = hm[b, i]
            o_comp[b, i] = comp[b, i]


@nb.njit(**_KERNEL)
def _observe_one(rp, rv, rh, hp, hv, hr, hm, P, robot, humans, mask):
    r = P[ROBOT_R]
    robot[0] = abs(rp[1] - P[GOAL_Y])
    robot[1] = rv[0]
    robot[2] = rv[1]
    robot[3] = P[V_PREF]
    robot[4] = r
    robot[5] = rp[0]
    robot[6] = P[DOOR_HALF]
    if robot.shape[0] > 7:  # a unicycle's heading
        robot[7] = np.cos(rh)
        robot[8] = np.sin(rh)
    for i in range(hm.shape[0]):
        if hm[i]:
            qx = hp[i, 0] - rp[0]
            qy = hp[i, 1] - rp[1]
            humans[i, 0] = qx
            humans[i, 1] = qy
            humans[i, 2] = hv[i, 0]
            humans[i, 3] = hv[i, 1]
            humans[i, 4] = hr[i]
            humans[i, 5] = np.sqrt(qx * qx + qy * qy)
            humans[i, 6] = hr[i] + r
            mask[i] = 1
        else:
            for c in range(7):
                humans[i, c] = 0.0
            mask[i] = 0


@nb.njit(**_KERNEL)
def _observe_scenes(rp, rv, rh, hp, hv, hr, hm, P, robot, humans, mask):
    for b in range(rp.shape[0]):
        _observe_one(
            rp[b], rv[b], rh[b], hp[b], hv[b], hr[b], hm[b], P, robot[b], humans[b], mask[b]
        )


@nb.njit(**_KERNEL)
def _lookahead_scenes(
    rp,
    rv,
    rh,
    steps,
    hp,
    hv,
    hg,
    hr,
    hm,
    pend,
    react,
    comp,
    n_actions,
    moves,
    P,
    rwalls,
    opoint,
    odir,
    onext,
    oprev,
    oconvex,
    node_edge,
    node_left,
    node_right,
    robot,
    humans,
    mask,
    reward,
    event,
    d_t,
    n_hp,
    n_hv,
    n_hg,
    n_pend,
    n_react,
    o_rp,
    o_rv,
    terms,
    apos,
    avel,
    apref,
    arad,
    amax,
    amask,
    ayield,
    anew,
    push,
    target,
    bounds,
    fbuf,
    ibuf,
):
    """Next observation, reward, event and d_t of every action of every scene.

    Humans who cannot see the robot move the same way under every move without a beep, so
    their step is solved once for those actions (crowd variant 0) and once per beep action.
    """
    visible = P[VISIBLE] != 0.0
    kin = int(P[KIN])
    for b in range(rp.shape[0]):
        for a in range(n_actions):
            move = a % N_MOVES
            beep = a >= N_MOVES
            vx, vy, heading = _motion(kin, moves[move, 0], moves[move, 1], rh[b], P[DT])
            variant = a if visible else (0 if not beep else a - 16)
            if visible or a == 0 or beep:
                _crowd_step(
                    steps[b],
                    hp[b],
                    hv[b],
                    hg[b],
                    hr[b],
                    hm[b],
                    pend[b],
                    react[b],
                    comp[b],
                    rp[b],
                    vx,
                    vy,
                    beep,
                    P,
                    opoint,
                    odir,
                    onext,
                    oprev,
                    oconvex,
                    node_edge,
                    node_left,
                    node_right,
                    n_hp[variant],
                    n_hv[variant],
                    n_hg[variant],
                    n_pend[variant],
                    n_react[variant],
                    apos,
                    avel,
                    apref,
                    arad,
                    amax,
                    amask,
                    ayield,
                    anew,
                    push,
                    target,
                    bounds,
                    fbuf,
                    ibuf,
                )
            reward[b, a], event[b, a], d_t[b, a] = _robot_outcome(
                steps[b],
                rp[b],
                vx,
                vy,
                beep,
                hp[b],
                n_hp[variant],
                hr[b],
                hm[b],
                P,
                rwalls,
                o_rp,
                o_rv,
                terms,
            )
            _observe_one(
                o_rp,
                o_rv,
                heading,
                n_hp[variant],
                n_hv[variant],
                hr[b],
                hm[b],
                P,
                robot[b, a],
                humans[b, a],
                mask[b, a],
            )


# ---------------------------------------------------------------------------------------------


class _Scratch(NamedTuple):
    apos: np.ndarray
    avel: np.ndarray
    apref: np.ndarray
    arad: np.ndarray
    amax: np.ndarray
    amask: np.ndarray
    ayield: np.ndarray
    anew: np.ndarray
    push: np.ndarray
    target: np.ndarray
    bounds: np.ndarray
    fbuf: np.ndarray
    ibuf: np.ndarray


class World:
    """A world config compiled for the batched step: parameters, walls and obstacle tree."""

    def __init__(self, cfg: WorldConfig):
        self.cfg = cfg
        p = np.zeros(N_PARAMS)
        p[[DT, T_LIMIT, GOAL_Y, ROBOT_R, V_PREF, H_SPEED, ORCA_PAD, HEARING, CLEARANCE, DELAY]] = (
            cfg.time_step,
            cfg.time_limit,
            cfg.goal_y,
            cfg.robot_radius,
            cfg.robot_v_pref,
            cfg.human_max_speed,
            cfg.safety_space / 2,
            cfg.hearing_range,
            cfg.clearance,
            cfg.reaction_delay,
        )
        p[[R_COLL, R_TIMEOUT, R_SUCC, R_SUCC_T, DISC_D, DISC_BASE, DISC_SLOPE, R_STEP, R_BEEP]] = (
            cfg.reward_collision,
            cfg.reward_timeout,
            cfg.reward_success,
            cfg.reward_success_time,
            cfg.discomfort_dist,
            cfg.discomfort_base,
            cfg.discomfort_slope,
            cfg.reward_step,
            cfg.reward_beep,
        )
        p[YIELD_TH_OBST] = (
            cfg.time_horizon_obst
            if cfg.yield_time_horizon_obst is None
            else cfg.yield_time_horizon_obst
        )
        p[[NB_DIST, TH, TH_OBST, MAX_NB, MODEL, VISIBLE, DOOR_HALF]] = (
            cfg.neighbor_dist,
            cfg.time_horizon,
            cfg.time_horizon_obst,
            cfg.max_neighbors,
            response_code(cfg.response),
            float(cfg.robot_visible),
            cfg.door_width / 2,
        )
        p[KIN] = UNICYCLE if cfg.kinematics == "unicycle" else HOLONOMIC
        p[[BX0, BX1, BY0, BY1]] = human_bounds(cfg)
        self.params = p
        self.bounds = p[[BX0, BX1, BY0, BY1]].copy()
        self.moves = move_table(cfg)
        """(17, 2) the move table: velocities, or a unicycle's (speed, turn rate)."""
        self.move_columns = MOVE_COLUMNS[cfg.kinematics]
        self.robot_features = robot_features(cfg)
        self.robot_walls = robot_walls(cfg)
        self.obstacles: ObstacleSet = build_obstacles(human_walls(cfg))
        self._local = threading.local()

    # -- state ---------------------------------------------------------------------------------

    def initial_state(
        self, scenarios: list[Scenario], n_max: int, rngs: list[np.random.Generator]
    ) -> WorldState:
        """Scenes at t = 0 from scenarios (humans standing, goal = start, robot at rest); each
        human's compliance is drawn from that scene's generator."""
        b = len(scenarios)
        state = WorldState(
            robot_pos=np.zeros((b, 2)),
            robot_vel=np.zeros((b, 2)),
            robot_heading=np.full(b, self.cfg.robot_start_heading),
            step=np.zeros(b, dtype=np.int64),
            human_pos=np.zeros((b, n_max, 2)),
            human_vel=np.zeros((b, n_max, 2)),
            human_goal=np.zeros((b, n_max, 2)),
            human_radius=np.full((b, n_max), self.cfg.human_radius),
            mask=np.zeros((b, n_max), dtype=np.bool_),
            pending=np.zeros((b, n_max, 2)),
            react_at=np.full((b, n_max), np.inf),
            complies=np.zeros((b, n_max), dtype=np.bool_),
        )
        for i, (sc, rng) in enumerate(zip(scenarios, rngs)):
            n = len(sc.humans)
            if n > n_max:
                raise ValueError(f"scenario {i} has {n} humans, more than n_max = {n_max}")
            state.robot_pos[i] = sc.robot
            state.human_pos[i, :n] = sc.humans
            state.human_goal[i, :n] = sc.humans
            state.mask[i, :n] = True
            state.complies[i, :n] = rng.random(n) < self.cfg.compliance
        return state

    def _scratch(self, n: int) -> _Scratch:
        cache = getattr(self._local, "scratch", None)
        if cache is None:
            cache = self._local.scratch = {}
        if n not in cache:
            fbuf, ibuf = workspace(n + 1, self.obstacles, int(self.cfg.max_neighbors))
            cache[n] = _Scratch(
                apos=np.zeros((n + 1, 2)),
                avel=np.zeros((n + 1, 2)),
                apref=np.zeros((n + 1, 2)),
                arad=np.zeros(n + 1),
                amax=np.zeros(n + 1),
                amask=np.zeros(n + 1, dtype=np.bool_),
                ayield=np.zeros(n + 1, dtype=np.bool_),
                anew=np.zeros((n + 1, 2), np.float32),
                push=np.zeros((n, 2)),
                target=np.zeros(2),
                bounds=self.bounds.copy(),
                fbuf=fbuf,
                ibuf=ibuf,
            )
        return cache[n]

    # -- dynamics ------------------------------------------------------------------------------

    def motion(self, state: WorldState, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The robot's velocity (B, 2) and new heading (B,) under each scene's action (the
        same numbers `lookahead` and `step` use)."""
        vel, heading = np.empty((len(actions), 2)), np.empty(len(actions))
        _motions(
            int(self.params[KIN]),
            self.moves,
            np.asarray(actions, dtype=np.int64) % N_MOVES,
            state.robot_heading,
            self.cfg.time_step,
            vel,
            heading,
        )
        return vel, heading

    def step(self, state: WorldState, actions: np.ndarray) -> tuple[WorldState, StepOutcome]:
        """Advance every scene by one step with its action (move + 17 * beep)."""
        actions = np.asarray(actions).reshape(-1)
        if not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(f"actions must be integers, got dtype {actions.dtype}")
        if actions.size and (actions.min() < 0 or actions.max() >= 2 * N_MOVES):
            raise ValueError(f"actions must be in [0, {2 * N_MOVES}), got {actions}")
        if actions.shape != state.step.shape:
            raise ValueError(
                f"{len(state.step)} scenes need {len(state.step)} actions, got {actions.shape}"
            )
        velocities, headings = self.motion(state, actions)
        return self._advance(state, velocities, actions >= N_MOVES, headings)

    def step_velocity(
        self, state: WorldState, velocities: np.ndarray, beeps: np.ndarray
    ) -> tuple[WorldState, StepOutcome]:
        """Advance every scene by one step with the robot driving at `velocities` (B, 2), any
        holonomic velocity (the ORCA robot's), beeping where `beeps` (B,) is True. A unicycle
        robot takes only its moves: use `step`."""
        if self.cfg.kinematics != "holonomic":
            raise ValueError(
                f"a {self.cfg.kinematics} robot drives only its moves: use World.step(actions)"
            )
        b = state.mask.shape[0]
        velocities = np.ascontiguousarray(velocities, dtype=np.float64)
        if velocities.shape != (b, 2):
            raise ValueError(f"{b} scenes need velocities (B, 2), got {velocities.shape}")
        if not np.all(np.isfinite(velocities)):
            raise ValueError("robot velocities must be finite")
        headings = np.empty(b)
        _motions(
            HOLONOMIC,
            velocities,
            np.full(b, -1),
            state.robot_heading,
            0.0,
            velocities.copy(),
            headings,
        )
        return self._advance(state, velocities, beeps, headings)

    def _advance(
        self, state: WorldState, velocities: np.ndarray, beeps: np.ndarray, headings: np.ndarray
    ) -> tuple[WorldState, StepOutcome]:
        b, n = state.mask.shape
        beeps = np.ascontiguousarray(beeps, dtype=np.bool_)
        if beeps.shape != (b,):
            raise ValueError(f"{b} scenes need beeps (B,), got {beeps.shape}")
        new = WorldState(*(np.empty_like(a) for a in state))
        out = StepOutcome(
            reward=np.empty(b),
            event=np.empty(b, dtype=np.int8),
            terms=np.empty((b, len(TERMS))),
            d_t=np.empty(b),
            beeped=np.empty(b, dtype=np.bool_),
        )
        _step_scenes(
            *state,
            velocities,
            beeps,
            headings,
            self.params,
            self.robot_walls,
            *self.obstacles,
            *new,
            *out,
            *self._scratch(n),
        )
        return new, out

    def collision_cause(self, before: WorldState, index: int, velocity: np.ndarray) -> str:
        """Why scene `index` collided in the step from `before` with the robot driving at
        `velocity`: `last_step` (the step the time limit ends), `wall`, `robot` (it drove into
        a human standing where the step began) or `human` (the human walked into it)."""
        if before.step[index] + 1 >= self.cfg.max_steps:
            return "last_step"
        r = self.cfg.robot_radius
        p0 = before.robot_pos[index]
        p1 = p0 + np.asarray(velocity, dtype=np.float64) * self.cfg.time_step
        if any(
            segment_distance(p0[0], p0[1], p1[0], p1[1], *w[0], *w[1]) < r for w in self.robot_walls
        ):
            return "wall"
        m = before.mask[index]
        gaps = [
            point_segment_distance(h[0], h[1], p0[0], p0[1], p1[0], p1[1]) - hr - r
            for h, hr in zip(before.human_pos[index][m], before.human_radius[index][m])
        ]
        return "robot" if gaps and min(gaps) < 0.0 else "human"

    def observe(self, state: WorldState) -> Observation:
        """Observations (float32, mask int8) of every scene."""
        b, n = state.mask.shape
        obs = Observation(
            robot=np.empty((b, len(self.robot_features)), np.float32),
            humans=np.empty((b, n, len(HUMAN_FEATURES)), np.float32),
            mask=np.empty((b, n), np.int8),
        )
        _observe_scenes(
            state.robot_pos,
            state.robot_vel,
            state.robot_heading,
            state.human_pos,
            state.human_vel,
            state.human_radius,
            state.mask,
            self.params,
            *obs,
        )
        return obs

    def lookahead(self, state: WorldState, n_actions: int) -> Lookahead:
        """Next observations, rewards, events and d_t of actions 0..n_actions-1 (17 or 34) in
        every scene: one compiled call, the same pieces `step` runs."""
        if n_actions not in (N_MOVES, 2 * N_MOVES):
            raise ValueError(f"n_actions must be {N_MOVES} or {2 * N_MOVES}, got {n_actions}")
        b, n = state.mask.shape
        out = Lookahead(
            robot=np.empty((b, n_actions, len(self.robot_features)), np.float32),
            humans=np.empty((b, n_actions, n, len(HUMAN_FEATURES)), np.float32),
            mask=np.empty((b, n_actions, n), np.int8),
            reward=np.empty((b, n_actions)),
            event=np.empty((b, n_actions), np.int8),
            d_t=np.empty((b, n_actions)),
        )
        variants = n_actions
        crowd = (
            np.empty((variants, n, 2)),
            np.empty((variants, n, 2)),
            np.empty((variants, n, 2)),
            np.empty((variants, n, 2)),
            np.empty((variants, n)),
        )
        _lookahead_scenes(
            *state,
            n_actions,
            self.moves,
            self.params,
            self.robot_walls,
            *self.obstacles,
            *out,
            *crowd,
            np.empty(2),
            np.empty(2),
            np.empty(len(TERMS)),
            *self._scratch(n),
        )
        return out
