"""The world's dynamics: one pure, compiled, batched step shared by every caller.

`World.step` advances B elevator scenes by one time step (the robot's move, its beep, the
humans' response and ORCA, the episode event and the reward table of SPEC.md); the single and
the vector environment both call it, and `World.lookahead` calls the same compiled pieces for
every candidate action of every scene at once (one call per decision). Nothing here keeps
state between calls: a `WorldState` goes in, a new one comes out.

The compiled kernels take the NamedTuples themselves (numba types them field by field): the
`WorldState`, the world's `Params`, the walls' `ObstacleSet`, the `Crowd` rows a crowd step
writes, the `StepOutcome` or `Lookahead` it fills and a scene's `_Scratch`.
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import numba as nb
import numpy as np

from elevnav.world.config import WorldConfig, units_per_metre
from elevnav.world.crowd import RADIAL, beep_response, response_code
from elevnav.world.geometry import (
    MOVE_COLUMNS,
    N_MOVES,
    human_bounds,
    human_walls,
    landing_bounds,
    move_table,
    point_segment_distance,
    robot_walls,
    segment_distance,
)
from elevnav.world.orca import (
    ObstacleSet,
    OrcaParams,
    build_obstacles,
    exact,
    solve_scene,
    workspace,
)
from elevnav.world.reach import ways_blocked
from elevnav.world.scenarios import Scenario
from elevnav.world.social_force import social_force_scene

__all__ = [
    "EVENTS",
    "COLLISION_CAUSES",
    "TERMS",
    "ROBOT_FEATURES",
    "HUMAN_FEATURES",
    "HEADING_FEATURES",
    "TIME_FEATURES",
    "robot_features",
    "World",
    "WorldState",
    "Params",
    "Crowd",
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
TIME_FEATURES = ("time_left",)


def robot_features(cfg: WorldConfig) -> tuple[str, ...]:
    """The robot's observed features in `cfg`'s world: ROBOT_FEATURES, for a unicycle robot
    its heading (cos, sin), which its velocity does not give while it stands, and with
    `observe_time` the time left as a fraction of the limit."""
    heading = HEADING_FEATURES if cfg.kinematics == "unicycle" else ()
    return ROBOT_FEATURES + heading + (TIME_FEATURES if cfg.observe_time else ())


HUMAN_FEATURES = ("p_x", "p_y", "v_x", "v_y", "r_i", "d_i", "r_i + r")


def episode_end(event: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gymnasium's (terminated, truncated) of event codes: success or collision; timeout."""
    event = np.asarray(event)
    return (event == SUCCESS) | (event == COLLISION), event == TIMEOUT


HOLONOMIC, UNICYCLE, UNICYCLE_ARC = 0, 1, 2
"""Codes of the robot's drive in `Params`: WorldConfig.kinematics, and for a unicycle its
`unicycle_step` (turn then drive, or an arc)."""
TIME_EPS = 1e-9
STILL = 0.01
"""Below this fraction of v_pref the robot counts as standing for the beep's heading."""


class Params(NamedTuple):
    """A world config as the compiled code reads it (`World.params`)."""

    dt: float
    time_limit: float
    goal_y: float
    goal_dir: float
    """+1: the goal lies at y >= goal_y (entry); -1: at y <= goal_y (exit)."""
    robot_radius: float
    v_pref: float
    human_speed: float
    orca_pad: float
    """Added to every ORCA radius: half the safety space."""
    hearing: float
    clearance: float
    delay: float
    r_collision: float
    r_timeout: float
    r_success: float
    r_success_time: float
    discomfort_dist: float
    discomfort_base: float
    discomfort_slope: float
    r_step: float
    r_beep: float
    orca: OrcaParams
    yield_time_horizon_obst: float
    response: int
    """`elevnav.world.crowd.response_code` of the beep response."""
    visible: bool
    door_half_width: float
    kinematics: int
    """HOLONOMIC, UNICYCLE or UNICYCLE_ARC."""
    observe_time: bool
    social_force: bool
    """Whether humans walk by the social force (elevnav.world.social_force), not ORCA."""
    metre: float
    """World units per metre (`units_per_metre`): the social force's scale."""

    @staticmethod
    def of(cfg: WorldConfig) -> Params:
        """The parameters of `cfg`."""
        return Params(
            dt=float(cfg.time_step),
            time_limit=float(cfg.time_limit),
            goal_y=float(cfg.goal_y),
            goal_dir=float(cfg.goal_dir),
            robot_radius=float(cfg.robot_radius),
            v_pref=float(cfg.robot_v_pref),
            human_speed=float(cfg.human_max_speed),
            orca_pad=float(cfg.safety_space / 2),
            hearing=float(cfg.hearing_range),
            clearance=float(cfg.clearance),
            delay=float(cfg.reaction_delay),
            r_collision=float(cfg.reward_collision),
            r_timeout=float(cfg.reward_timeout),
            r_success=float(cfg.reward_success),
            r_success_time=float(cfg.reward_success_time),
            discomfort_dist=float(cfg.discomfort_dist),
            discomfort_base=float(cfg.discomfort_base),
            discomfort_slope=float(cfg.discomfort_slope),
            r_step=float(cfg.reward_step),
            r_beep=float(cfg.reward_beep),
            orca=exact(cfg.orca),
            yield_time_horizon_obst=float(
                cfg.time_horizon_obst
                if cfg.yield_time_horizon_obst is None
                else cfg.yield_time_horizon_obst
            ),
            response=int(response_code(cfg.response)),
            visible=bool(cfg.robot_visible),
            door_half_width=float(cfg.door_width / 2),
            kinematics=(
                HOLONOMIC
                if cfg.kinematics == "holonomic"
                else UNICYCLE_ARC
                if cfg.unicycle_step == "arc"
                else UNICYCLE
            ),
            observe_time=bool(cfg.observe_time),
            social_force=cfg.human_motion == "social-force",
            metre=float(units_per_metre(cfg)),
        )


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
    # and it has responded to a beep, so it yields: ORCA's yield_time_horizon_obst; NaN: it
    # will turn to the door, to `pending`, when the robot arrives: WorldConfig.door_turn)
    complies: np.ndarray  # (B, N) bool: heeds beeps this episode

    def take(self, index: np.ndarray | slice) -> WorldState:
        """The scenes at `index` (a new state)."""
        return WorldState(*(np.ascontiguousarray(a[index]) for a in self))

    def put(self, index, other: WorldState, source=slice(None)) -> None:
        """Overwrite the scenes at `index` with `other`'s scenes at `source`, in place."""
        for mine, theirs in zip(self, other):
            mine[index] = theirs[source]


class StepOutcome(NamedTuple):
    """Per scene: reward, event code (see EVENTS), reward terms (B, 7), d_t, whether it
    beeped, and the gap: the least of d_t and the robot's distance to a wall minus its radius."""

    reward: np.ndarray
    event: np.ndarray
    terms: np.ndarray
    d_t: np.ndarray
    beeped: np.ndarray
    gap: np.ndarray


class Observation(NamedTuple):
    """Robot features (..., 7, or 9 for a unicycle: `robot_features`), human features
    (..., N, 7) relative to the robot, mask (..., N)."""

    robot: np.ndarray
    humans: np.ndarray
    mask: np.ndarray


class Lookahead(NamedTuple):
    """For B scenes and A actions: next observations (B, A, ...), reward, event, d_t and the
    gap to people and walls (B, A; see StepOutcome)."""

    robot: np.ndarray
    humans: np.ndarray
    mask: np.ndarray
    reward: np.ndarray
    event: np.ndarray
    d_t: np.ndarray
    gap: np.ndarray


# ---------------------------------------------------------------------------------------------
# Compiled pieces. `_KERNEL` functions allocate nothing: scratch comes from `_Scratch`.

_KERNEL = dict(cache=True, error_model="numpy", _nrt=False)


class Crowd(NamedTuple):
    """Where a crowd step writes the humans' new state: row `j` of each array (the scene in
    `World.step`, the crowd variant in `World.lookahead`)."""

    pos: np.ndarray
    vel: np.ndarray
    goal: np.ndarray
    pending: np.ndarray
    react_at: np.ndarray


class _Scratch(NamedTuple):
    """One scene's working memory: ORCA's agents (the humans, then the robot), the push of
    the radial response, a beep's target and the humans' bounds, ORCA's own buffers."""

    agent_pos: np.ndarray
    agent_vel: np.ndarray
    agent_pref: np.ndarray
    agent_radius: np.ndarray
    agent_max_speed: np.ndarray
    agent_present: np.ndarray
    agent_yields: np.ndarray
    agent_new_vel: np.ndarray
    push: np.ndarray
    target: np.ndarray
    bounds: np.ndarray
    orca_floats: np.ndarray
    orca_ints: np.ndarray
    force_work: np.ndarray


@nb.njit(**_KERNEL)
def _crowd_step(state, b, vx, vy, beep, p, obstacles, out, j, s):
    """Move scene b's humans through one step while the robot drives at (vx, vy) (beeping
    if `beep`), into row j of `out` (a Crowd)."""
    pos = state.human_pos[b]
    vel = state.human_vel[b]
    radius = state.human_radius[b]
    present = state.mask[b]
    robot = state.robot_pos[b]
    new_pos = out.pos[j]
    new_vel = out.vel[j]
    goal = out.goal[j]
    pending = out.pending[j]
    react_at = out.react_at[j]
    push = s.push
    n = present.shape[0]
    dt = p.dt
    t = state.step[b] * dt
    for i in range(n):
        goal[i, 0] = state.human_goal[b, i, 0]
        goal[i, 1] = state.human_goal[b, i, 1]
        pending[i, 0] = state.pending[b, i, 0]
        pending[i, 1] = state.pending[b, i, 1]
        react_at[i] = state.react_at[b, i]
        push[i, 0] = 0.0
        push[i, 1] = 0.0
    if robot[1] + p.robot_radius >= 0.0:  # the robot has arrived: door-turners set off
        for i in range(n):
            if present[i] and np.isnan(react_at[i]):
                goal[i, 0] = pending[i, 0]
                goal[i, 1] = pending[i, 1]
                react_at[i] = np.inf
    if beep:
        # The heading of the robot's velocity; a robot that (nearly) stands still faces its
        # goal (+y into the cabin, -y out of it), so a creeping ORCA robot does not beep
        # along a random direction.
        speed = np.sqrt(vx * vx + vy * vy)
        moving = speed > STILL * p.v_pref
        ux = vx / speed if moving else 0.0
        uy = vy / speed if moving else p.goal_dir
        for i in range(n):
            # A response already on its way is not restarted by a later beep (with
            # reaction_delay > 0 a robot beeping every step would otherwise hold it off).
            if (
                present[i]
                and state.complies[b, i]
                and not -np.inf < react_at[i] < np.inf
                and beep_response(
                    p.response,
                    pos[i, 0],
                    pos[i, 1],
                    radius[i],
                    robot[0],
                    robot[1],
                    p.robot_radius,
                    ux,
                    uy,
                    p.hearing,
                    p.clearance,
                    s.bounds[_side(pos[i, 1])],
                    s.target,
                )
            ):
                pending[i, 0] = s.target[0]
                pending[i, 1] = s.target[1]
                react_at[i] = t + p.delay
    for i in range(n):
        if present[i] and -np.inf < react_at[i] <= t + TIME_EPS:
            if p.response == RADIAL:
                push[i, 0] = pending[i, 0]
                push[i, 1] = pending[i, 1]
            else:
                goal[i, 0] = pending[i, 0]
                goal[i, 1] = pending[i, 1]
            react_at[i] = -np.inf  # responded: no response pending, and it yields
    vmax = p.human_speed
    for i in range(n):
        s.agent_pos[i, 0] = pos[i, 0]
        s.agent_pos[i, 1] = pos[i, 1]
        s.agent_vel[i, 0] = vel[i, 0]
        s.agent_vel[i, 1] = vel[i, 1]
        px = (goal[i, 0] - pos[i, 0]) / dt
        py = (goal[i, 1] - pos[i, 1]) / dt
        norm = np.sqrt(px * px + py * py)
        if norm > vmax:
            px *= vmax / norm
            py *= vmax / norm
        s.agent_pref[i, 0] = px
        s.agent_pref[i, 1] = py
        s.agent_radius[i] = radius[i] + p.orca_pad
        s.agent_max_speed[i] = vmax
        s.agent_present[i] = present[i]
        s.agent_yields[i] = react_at[i] == -np.inf
    # The robot is agent n: present only when humans can see it; it keeps its own velocity.
    s.agent_pos[n, 0] = robot[0]
    s.agent_pos[n, 1] = robot[1]
    s.agent_vel[n, 0] = vx
    s.agent_vel[n, 1] = vy
    s.agent_pref[n, 0] = vx
    s.agent_pref[n, 1] = vy
    s.agent_radius[n] = p.robot_radius + p.orca_pad
    s.agent_max_speed[n] = p.v_pref
    s.agent_present[n] = p.visible
    s.agent_yields[n] = False
    if p.social_force:
        social_force_scene(
            s.agent_pos,
            s.agent_vel,
            s.agent_pref,
            s.agent_radius,
            s.agent_max_speed,
            s.agent_present,
            n,
            s.bounds[0],
            dt,
            p.metre,
            s.force_work,
            s.agent_new_vel,
        )
    else:
        solve_scene(
            s.agent_pos,
            s.agent_vel,
            s.agent_pref,
            s.agent_radius,
            s.agent_max_speed,
            s.agent_present,
            s.agent_new_vel,
            p.orca,
            s.agent_yields,
            p.yield_time_horizon_obst,
            obstacles,
            s.orca_floats,
            s.orca_ints,
        )
    for i in range(n):
        if not present[i]:
            new_pos[i, 0] = pos[i, 0]
            new_pos[i, 1] = pos[i, 1]
            new_vel[i, 0] = 0.0
            new_vel[i, 1] = 0.0
            continue
        _integrate(i, pos, s.agent_new_vel, push, dt, s.bounds, new_pos, new_vel)
    # A push (radial model) comes on top of ORCA, so it could walk a human into another: such
    # a push is dropped. A pushed human stays where it ends up.
    for i in range(n):
        if present[i] and (push[i, 0] != 0.0 or push[i, 1] != 0.0):
            for k in range(n):
                if k != i and present[k]:
                    dx = new_pos[i, 0] - new_pos[k, 0]
                    dy = new_pos[i, 1] - new_pos[k, 1]
                    if dx * dx + dy * dy < (radius[i] + radius[k]) ** 2:
                        push[i, 0] = 0.0
                        push[i, 1] = 0.0
                        _integrate(i, pos, s.agent_new_vel, push, dt, s.bounds, new_pos, new_vel)
                        break
            goal[i, 0] = new_pos[i, 0]
            goal[i, 1] = new_pos[i, 1]


@nb.njit(**_KERNEL)
def _motion(kinematics, m0, m1, heading, dt):
    """The robot's velocity over the step and new heading for move (m0, m1) of the move
    table: a holonomic robot drives at velocity (m0, m1) and faces where it moves; a unicycle
    ends the step turned by m1 x dt (kept in [-pi, pi)). UNICYCLE first turns, then drives at
    speed m0 along its new heading; UNICYCLE_ARC drives the arc of a differential drive at
    (m0, m1), whose chord points half-way through the turn and is sinc(m1 dt / 2) of m0 dt."""
    if kinematics == HOLONOMIC:
        if m0 == 0.0 and m1 == 0.0:
            return m0, m1, heading
        return m0, m1, np.arctan2(m1, m0)
    h = heading + m1 * dt
    h = (h + np.pi) % (2.0 * np.pi) - np.pi
    if kinematics == UNICYCLE:
        return m0 * np.cos(h), m0 * np.sin(h), h
    half = 0.5 * m1 * dt
    speed = m0 if half == 0.0 else m0 * np.sin(half) / half
    return speed * np.cos(heading + half), speed * np.sin(heading + half), h


@nb.njit(**_KERNEL)
def _motions(kinematics, moves, index, heading, dt, out_vel, out_heading):
    """`_motion` of move index[b] of the move table from heading[b], for every scene b."""
    for b in range(heading.shape[0]):
        out_vel[b, 0], out_vel[b, 1], out_heading[b] = _motion(
            kinematics, moves[index[b], 0], moves[index[b], 1], heading[b], dt
        )


@nb.njit(**_KERNEL)
def _side(y):
    """Which of a scene's bounds (World.bounds rows) hold a human at y: 0 the cabin's, 1 the
    landing's (people stay on their side of the door line)."""
    return 0 if y >= 0.0 else 1


@nb.njit(**_KERNEL)
def _integrate(i, pos, orca_vel, push, dt, bounds, new_pos, new_vel):
    """Human i's new velocity (ORCA's plus any push) and position, kept on its side of the
    door line (in the cabin, or on the landing)."""
    nvx = np.float64(orca_vel[i, 0]) + push[i, 0]
    nvy = np.float64(orca_vel[i, 1]) + push[i, 1]
    new_vel[i, 0] = nvx
    new_vel[i, 1] = nvy
    box = bounds[_side(pos[i, 1])]
    new_pos[i, 0] = min(box[1], max(box[0], pos[i, 0] + nvx * dt))
    new_pos[i, 1] = min(box[3], max(box[2], pos[i, 1] + nvy * dt))


@nb.njit(**_KERNEL)
def _robot_outcome(p, state, b, vx, vy, beep, humans_after, walls, new_pos, new_vel, terms):
    """Scene b's robot move at (vx, vy) while its humans move to `humans_after`: the robot's
    new position and velocity, the step's reward terms; returns (reward, event, d_t, gap)."""
    dt = p.dt
    r = p.robot_radius
    rp = state.robot_pos[b]
    before = state.human_pos[b]
    radius = state.human_radius[b]
    present = state.mask[b]
    nx = rp[0] + vx * dt
    ny = rp[1] + vy * dt
    new_pos[0] = nx
    new_pos[1] = ny
    new_vel[0] = vx
    new_vel[1] = vy
    d_t = np.inf
    for i in range(present.shape[0]):
        if not present[i]:
            continue
        # Closest approach of the two straight-line motions during the step.
        d0x = before[i, 0] - rp[0]
        d0y = before[i, 1] - rp[1]
        ex = (humans_after[i, 0] - nx) - d0x
        ey = (humans_after[i, 1] - ny) - d0y
        ee = ex * ex + ey * ey
        s = 0.0 if ee == 0.0 else min(1.0, max(0.0, -(d0x * ex + d0y * ey) / ee))
        cx = d0x + s * ex
        cy = d0y + s * ey
        gap = np.sqrt(cx * cx + cy * cy) - radius[i] - r
        d_t = min(d_t, gap)
    hit_wall = False
    gap = d_t
    for w in range(walls.shape[0]):
        distance = segment_distance(
            rp[0],
            rp[1],
            nx,
            ny,
            walls[w, 0, 0],
            walls[w, 0, 1],
            walls[w, 1, 0],
            walls[w, 1, 1],
        )
        if distance < r:
            hit_wall = True
        gap = min(gap, distance - r)
    for k in range(terms.shape[0]):
        terms[k] = 0.0
    t_next = (state.step[b] + 1) * dt
    if d_t < 0.0 or hit_wall:
        event = COLLISION
        terms[0] = p.r_collision
    elif t_next >= p.time_limit - TIME_EPS:
        event = TIMEOUT
        terms[1] = p.r_timeout
    elif (ny >= p.goal_y) if p.goal_dir > 0.0 else (ny <= p.goal_y):
        event = SUCCESS
        terms[2] = p.r_success + (p.time_limit - t_next) * p.r_success_time
    elif vx == 0.0 and vy == 0.0:  # stay
        event = RUNNING
        terms[3] = 0.0
    elif d_t < p.discomfort_dist:
        event = RUNNING
        terms[4] = p.discomfort_base + d_t * p.discomfort_slope
    else:
        event = RUNNING
        terms[5] = p.r_step
    if beep:
        terms[6] = p.r_beep
    reward = 0.0
    for k in range(terms.shape[0]):
        reward += terms[k]
    return reward, event, d_t, gap


@nb.njit(**_KERNEL)
def _step_scenes(state, vel, beeps, headings, p, walls, obstacles, new, out, s):
    """Every scene of `state` one step on, the robot driving at vel[b] (beeping where
    beeps[b], then facing headings[b]), into `new` (a WorldState) and `out` (a StepOutcome)."""
    crowd = Crowd(new.human_pos, new.human_vel, new.human_goal, new.pending, new.react_at)
    for b in range(vel.shape[0]):
        beep = beeps[b]
        vx = vel[b, 0]
        vy = vel[b, 1]
        _crowd_step(state, b, vx, vy, beep, p, obstacles, crowd, b, s)
        out.reward[b], out.event[b], out.d_t[b], out.gap[b] = _robot_outcome(
            p,
            state,
            b,
            vx,
            vy,
            beep,
            new.human_pos[b],
            walls,
            new.robot_pos[b],
            new.robot_vel[b],
            out.terms[b],
        )
        out.beeped[b] = beep
        new.robot_heading[b] = headings[b]
        new.step[b] = state.step[b] + 1
        for i in range(state.mask.shape[1]):
            new.human_radius[b, i] = state.human_radius[b, i]
            new.mask[b, i] = state.mask[b, i]
            new.complies[b, i] = state.complies[b, i]


@nb.njit(**_KERNEL)
def _observe_one(
    p, pos, vel, heading, step, humans_pos, humans_vel, radius, present, robot, humans, mask
):
    """One scene's observation after `step` steps: the robot's features (`robot_features`:
    a unicycle's heading after the seven, the time left last) and the humans' relative to it."""
    r = p.robot_radius
    robot[0] = abs(pos[1] - p.goal_y)
    robot[1] = vel[0]
    robot[2] = vel[1]
    robot[3] = p.v_pref
    robot[4] = r
    robot[5] = pos[0]
    robot[6] = p.door_half_width
    if p.kinematics != HOLONOMIC:
        robot[7] = np.cos(heading)
        robot[8] = np.sin(heading)
    if p.observe_time:
        robot[robot.shape[0] - 1] = (p.time_limit - step * p.dt) / p.time_limit
    for i in range(present.shape[0]):
        if present[i]:
            qx = humans_pos[i, 0] - pos[0]
            qy = humans_pos[i, 1] - pos[1]
            humans[i, 0] = qx
            humans[i, 1] = qy
            humans[i, 2] = humans_vel[i, 0]
            humans[i, 3] = humans_vel[i, 1]
            humans[i, 4] = radius[i]
            humans[i, 5] = np.sqrt(qx * qx + qy * qy)
            humans[i, 6] = radius[i] + r
            mask[i] = 1
        else:
            for c in range(humans.shape[1]):
                humans[i, c] = 0.0
            mask[i] = 0


@nb.njit(**_KERNEL)
def _observe_scenes(p, state, obs):
    for b in range(state.mask.shape[0]):
        _observe_one(
            p,
            state.robot_pos[b],
            state.robot_vel[b],
            state.robot_heading[b],
            state.step[b],
            state.human_pos[b],
            state.human_vel[b],
            state.human_radius[b],
            state.mask[b],
            obs.robot[b],
            obs.humans[b],
            obs.mask[b],
        )


@nb.njit(**_KERNEL)
def _lookahead_scenes(state, n_actions, moves, p, walls, obstacles, look, crowd, robot, terms, s):
    """Next observation, reward, event and d_t of every action of every scene into `look`.

    Humans who cannot see the robot move the same way under every move without a beep, so
    their step is solved once for those actions (crowd variant 0) and once per beep action;
    `crowd` holds the variants, `robot` (new position, new velocity) and `terms` one
    action's robot outcome.
    """
    for b in range(state.mask.shape[0]):
        for a in range(n_actions):
            move = a % N_MOVES
            beep = a >= N_MOVES
            vx, vy, heading = _motion(
                p.kinematics, moves[move, 0], moves[move, 1], state.robot_heading[b], p.dt
            )
            variant = a if p.visible else (0 if not beep else a - N_MOVES + 1)
            if p.visible or a == 0 or beep:
                _crowd_step(state, b, vx, vy, beep, p, obstacles, crowd, variant, s)
            look.reward[b, a], look.event[b, a], look.d_t[b, a], look.gap[b, a] = _robot_outcome(
                p, state, b, vx, vy, beep, crowd.pos[variant], walls, robot[0], robot[1], terms
            )
            _observe_one(
                p,
                robot[0],
                robot[1],
                heading,
                state.step[b] + 1,
                crowd.pos[variant],
                crowd.vel[variant],
                state.human_radius[b],
                state.mask[b],
                look.robot[b, a],
                look.humans[b, a],
                look.mask[b, a],
            )


class World:
    """A world config compiled for the batched step: parameters, walls and obstacle tree."""

    def __init__(self, cfg: WorldConfig):
        self.cfg = cfg
        self.params = Params.of(cfg)
        self.bounds = np.array([human_bounds(cfg), landing_bounds(cfg)])
        """Where the humans' centres may be, [x0, x1, y0, y1]: in the cabin (row 0) and, for
        people waiting there, on the landing (row 1)."""
        self.moves = move_table(cfg)
        """(17, 2) the move table: velocities, or a unicycle's (speed, turn rate)."""
        self.move_columns = MOVE_COLUMNS[cfg.kinematics]
        self.robot_features = robot_features(cfg)
        self.robot_walls = robot_walls(cfg)
        self.obstacles: ObstacleSet = build_obstacles(human_walls(cfg))
        self._local = threading.local()

    def __getstate__(self) -> dict:
        """A World copies and pickles as its config: the per-thread scratch starts empty."""
        return {"cfg": self.cfg}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["cfg"])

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
            robot_heading=np.full(b, self.cfg.start_heading),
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
            if self.cfg.door_turn > 0:  # (drawn only then: other worlds' cases stay as they were)
                turns = rng.random(n) < self.cfg.door_turn
                x0, x1, y0, _ = self.bounds[0]
                half = self.cfg.door_width / 2 - self.cfg.human_radius
                door = np.stack(
                    [np.clip(sc.humans[:, 0], max(x0, -half), min(x1, half)), np.full(n, y0)], 1
                )
                state.pending[i, :n][turns] = door[turns]
                state.react_at[i, :n][turns] = np.nan
        return state

    def _scratch(self, n: int) -> _Scratch:
        cache = getattr(self._local, "scratch", None)
        if cache is None:
            cache = self._local.scratch = {}
        if n not in cache:
            floats, ints = workspace(n + 1, self.obstacles, int(self.cfg.max_neighbors))
            cache[n] = _Scratch(
                agent_pos=np.zeros((n + 1, 2)),
                agent_vel=np.zeros((n + 1, 2)),
                agent_pref=np.zeros((n + 1, 2)),
                agent_radius=np.zeros(n + 1),
                agent_max_speed=np.zeros(n + 1),
                agent_present=np.zeros(n + 1, dtype=np.bool_),
                agent_yields=np.zeros(n + 1, dtype=np.bool_),
                agent_new_vel=np.zeros((n + 1, 2), np.float32),
                push=np.zeros((n, 2)),
                target=np.zeros(2),
                bounds=self.bounds.copy(),
                orca_floats=floats,
                orca_ints=ints,
                force_work=np.zeros((n + 1, 8)),
            )
        return cache[n]

    # -- dynamics ------------------------------------------------------------------------------

    def motion(self, headings: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The robot's velocity (B, 2) and new heading (B,) under action b from heading b (the
        same numbers `lookahead` and `step` use)."""
        vel, heading = np.empty((len(actions), 2)), np.empty(len(actions))
        _motions(
            self.params.kinematics,
            self.moves,
            np.asarray(actions, dtype=np.int64) % N_MOVES,
            np.ascontiguousarray(headings, dtype=np.float64),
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
        velocities, headings = self.motion(state.robot_heading, actions)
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
        # It faces where it moves (a holonomic robot's heading is only drawn, never observed).
        moving = np.any(velocities != 0.0, axis=1)
        angle = np.arctan2(velocities[:, 1], velocities[:, 0])
        headings = np.where(moving, angle, state.robot_heading)
        return self._advance(state, velocities, beeps, headings)

    def step_unicycle(
        self, state: WorldState, commands: np.ndarray, beeps: np.ndarray
    ) -> tuple[WorldState, StepOutcome]:
        """Advance every scene by one step with a unicycle robot driving any (speed, turn
        rate) of `commands` (B, 2) (a smoothed command, not only a move), as `step` moves it
        (`WorldConfig.unicycle_step`), beeping where `beeps` (B,) is True."""
        if self.cfg.kinematics != "unicycle":
            raise ValueError("step_unicycle drives a unicycle robot: use step_velocity")
        b = state.mask.shape[0]
        commands = np.ascontiguousarray(commands, dtype=np.float64)
        if commands.shape != (b, 2) or not np.all(np.isfinite(commands)):
            raise ValueError(f"{b} scenes need finite (speed, turn rate) (B, 2) commands")
        vel, heading = np.empty((b, 2)), np.empty(b)
        _motions(
            self.params.kinematics,
            commands,
            np.arange(b, dtype=np.int64),
            np.ascontiguousarray(state.robot_heading, dtype=np.float64),
            self.cfg.time_step,
            vel,
            heading,
        )
        return self._advance(state, vel, beeps, heading)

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
            gap=np.empty(b),
        )
        _step_scenes(
            state,
            velocities,
            beeps,
            headings,
            self.params,
            self.robot_walls,
            self.obstacles,
            new,
            out,
            self._scratch(n),
        )
        if self.cfg.reward_beep_free is not None and beeps.any():
            where = np.flatnonzero(beeps)
            free = ~ways_blocked(
                self.cfg, state.human_pos[where], state.mask[where], state.robot_pos[where]
            )
            out.reward[where[free]] += self._free_beep_extra
            out.terms[where[free], TERMS.index("beep")] += self._free_beep_extra
        return new, out

    @property
    def _free_beep_extra(self) -> float:
        """What a beep where the way in is free costs beyond reward_beep (`reward_beep_free`)."""
        assert self.cfg.reward_beep_free is not None
        return self.cfg.reward_beep_free - self.cfg.reward_beep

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
        _observe_scenes(self.params, state, obs)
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
            gap=np.empty((b, n_actions)),
        )
        crowd = Crowd(  # a variant per action at most
            pos=np.empty((n_actions, n, 2)),
            vel=np.empty((n_actions, n, 2)),
            goal=np.empty((n_actions, n, 2)),
            pending=np.empty((n_actions, n, 2)),
            react_at=np.empty((n_actions, n)),
        )
        _lookahead_scenes(
            state,
            n_actions,
            self.moves,
            self.params,
            self.robot_walls,
            self.obstacles,
            out,
            crowd,
            np.empty((2, 2)),
            np.empty(len(TERMS)),
            self._scratch(n),
        )
        if self.cfg.reward_beep_free is not None and n_actions > N_MOVES:
            free = ~ways_blocked(self.cfg, state.human_pos, state.mask, state.robot_pos)
            out.reward[free, N_MOVES:] += self._free_beep_extra
        return out
