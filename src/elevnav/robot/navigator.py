"""The policy a robot runs: its pose, velocity and the people it sees in, a command out.

`Navigator.load(model, door=(x, y, yaw))` takes a model file (`.zip`, or an exported `.onnx`,
which decides without importing PyTorch). `decide(pose, velocity, people, stamp)` builds the
one scene the policy's lookahead needs from those inputs alone (crowd model `observed`,
`elevnav.policies.crowd_model`: goals unknown, each person predicted at their observed
velocity for a step) and returns a `Command`. A person seen overlapping the robot is moved
out to touch it first (`outside_robot`). See `elevnav.robot.frames` for the frames.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from elevnav.config import override, replace
from elevnav.policies.crowd_model import CROWD_MODELS, observed_state
from elevnav.policies.loading import load_policy_or_baseline
from elevnav.policies.value import ValuePolicy
from elevnav.robot.frames import DoorPose, _finite_vector, rotate
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import World, WorldState
from elevnav.world.geometry import N_MOVES

__all__ = [
    "Command",
    "Navigator",
    "PEOPLE_COLUMNS",
    "STATUSES",
    "outside_robot",
    "prediction_error",
]

PEOPLE_COLUMNS = ("x", "y", "vx", "vy", "radius")
"""The columns of `Navigator.decide`'s `people`, in the map frame."""
STATUSES = ("entering", "exiting", "inside", "outside", "gave_up")
"""What a Command's `status` can say: deciding (on the way in, or out: the model's task); the
robot is wholly inside, or for an exit wholly outside (it stops); the model's time limit has
passed since `reset` (it stops: wait for the next car)."""


class Command(NamedTuple):
    """One decision. `linear` (m/s, base_link x) and `angular` (rad/s) drive a differential
    drive; `vx`, `vy` are the velocity in base_link (a holonomic robot's command; a unicycle's
    is (linear, 0)), `map_vx`, `map_vy` the same step's velocity in the map frame. `beep`:
    say the clear-path phrase now. `action` is the model's action index (move + 17 x beep;
    -1 when it does not decide), `value` its score (reward + discount V(next)), `shielded`
    whether the shield or beep gate overrode the network's own best action, `ignored` how
    many of the people given stood outside the cabin (the model knows only the cabin's; an
    exit's also the landing in front of it, where people wait to get in)."""

    linear: float
    angular: float
    vx: float
    vy: float
    map_vx: float
    map_vy: float
    beep: bool
    action: int
    value: float
    shielded: bool
    status: str
    ignored: int
    crowd: int = 0
    """Which of the Navigator's crowd models (`Navigator.crowds`) this decision predicted
    with: 0, the model's own world, unless others are given."""


class Navigator:
    """A value model deciding for one robot from what it observes, free of any middleware.

    It knows only what `decide` is given (its pose and velocity in `map`, the people as
    circles with velocities) and its own clock since `reset`; the lookahead, the shield and
    any search run on the crowd model `crowd_model` built from those inputs.

    With `crowds` (further worlds: how else people might move, e.g. by the social force, or
    seeing the robot) it predicts with whichever of its own world and those has predicted the
    people's steps best so far this entry (`prediction_error` of each decision's predicted
    step against the next one's people, summed with a decay of `forget` per decision; ties
    and the first decision: its own world)."""

    def __init__(
        self,
        policy: ValuePolicy,
        world: WorldConfig,
        door: DoorPose | tuple[float, float, float] = (0.0, 0.0, math.pi / 2),
        name: str = "",
        crowds: tuple[WorldConfig, ...] = (),
        forget: float = 0.9,
    ):
        if not isinstance(policy, ValuePolicy):
            raise ValueError(
                f"a Navigator runs a value model, not {getattr(policy, 'name', policy)}"
            )
        if policy.crowd_model == "exact":
            raise ValueError("a Navigator cannot look ahead with the exact crowd: no robot has it")
        self.policy, self.cfg, self.name = policy, world, name
        self.world = World(world)
        if not 0.0 <= forget < 1.0:
            raise ValueError(f"forget must be in [0, 1), got {forget}")
        changes = list(policy.model_set)  # the file's rule's changes to the world it predicts
        own = World(override(world, changes)) if changes else self.world
        self.crowds = (own, *(World(override(c, changes)) for c in crowds))
        self.forget = forget
        policy.predict(policy.crowd_model, None)  # it acts in its own world
        self.door = DoorPose.of(door)
        self.reset()

    @classmethod
    def load(
        cls,
        model: str | Path,
        door: DoorPose | tuple[float, float, float] = (0.0, 0.0, math.pi / 2),
        cabin: tuple[float, float] | None = None,
        door_width: float | None = None,
        shield: bool = True,
        crowd_model: str | None = None,
        lookahead: int | None = None,
        beam: int | None = None,
        shield_margin: float | None = None,
        shield_hold: bool | None = None,
        unicycle_step: str | None = None,
        crowds: tuple[tuple[str, ...], ...] = (),
    ) -> Navigator:
        """A Navigator on model file `model` (.zip or .onnx) for the door at `door` (x, y,
        yaw into the cabin, in map). The cabin's (width, depth) and the door's width are the
        model's world's unless given; `lookahead` and `beam` search deeper
        (`ValuePolicy.search`); `crowd_model` is `observed` or `standing`; the shield keeps
        `shield_margin` (m) from people and walls where it can (with `shield_hold`, where it
        cannot, the widest gap it can); `unicycle_step="arc"` predicts
        the robot's own moves as a differential drive's arcs (the model's world's otherwise).
        `crowd_model`, `shield_margin` and `shield_hold` are the model file's rule unless given
        (`observed` where the file's lookahead is the simulator's, which no robot has).
        Each of `crowds` (`key=value` changes to the model's world, e.g.
        `("human_motion=social-force", "robot_visible=true")`) is a further crowd model it
        may predict with (see the class)."""
        path = str(model)
        if not path.endswith((".zip", ".onnx")):
            raise ValueError(f"a Navigator loads a model file (.zip or .onnx), got {path!r}")
        if crowd_model is not None and (crowd_model == "exact" or crowd_model not in CROWD_MODELS):
            choices = [m for m in CROWD_MODELS if m != "exact"]
            raise ValueError(f"crowd_model must be one of {choices}, got {crowd_model!r}")
        policy, world, name = load_policy_or_baseline(path, shield=shield)
        assert isinstance(policy, ValuePolicy)
        if crowd_model is None:
            crowd_model = "observed" if policy.crowd_model == "exact" else policy.crowd_model
        changes: dict[str, float | str] = {}
        if cabin is not None:
            width, depth = _finite_vector("cabin", cabin, 2)
            changes |= {"cabin_width": float(width), "cabin_depth": float(depth)}
        if door_width is not None:
            changes["door_width"] = float(door_width)
        if unicycle_step is not None:
            changes["unicycle_step"] = unicycle_step
        if changes:
            world = replace(world, **changes)
        if lookahead is not None or beam is not None:
            policy.search(lookahead or policy.depth, beam)
        policy.predict(crowd_model)
        if shield_margin is not None:
            policy.shield_margin = shield_margin
        if shield_hold is not None:
            policy.shield_hold = shield_hold
        others = tuple(override(world, list(changes)) for changes in crowds)
        return cls(policy, world, door, name, others)

    def reset(self, door: DoorPose | tuple[float, float, float] | None = None) -> None:
        """Start a new entry (optionally at another door): the clock restarts at the next
        `decide`, and the memory of beeps is cleared."""
        if door is not None:
            self.door = DoorPose.of(door)
        self._start: float | None = None
        self._last: float | None = None
        self.beeps: list[float] = []
        """When (stamps) this entry beeped."""
        self.errors = np.zeros(len(self.crowds))
        """Each crowd model's decayed sum of prediction errors this entry."""
        self._predicted: list[np.ndarray] | None = None

    def step_of(self, stamp: float) -> int:
        """The model's step count at `stamp` (time since the first decide after reset)."""
        assert self._start is not None
        return int(math.floor((stamp - self._start) / self.cfg.time_step + 1e-6))

    def decide(
        self,
        pose: tuple[float, float, float],
        velocity: tuple[float, float],
        people: np.ndarray,
        stamp: float,
    ) -> Command:
        """The command for the robot at `pose` (x, y, yaw in map) moving at `velocity` (vx, vy
        in map) among `people` ((N, 5): x, y, vx, vy, radius in map; N may be 0) at time
        `stamp` (s, non-decreasing)."""
        pose_ = _finite_vector("pose", pose, 3)
        vel = _finite_vector("velocity", velocity, 2)
        crowd = _people(people)
        if not isinstance(stamp, int | float) or not math.isfinite(stamp):
            raise ValueError(f"stamp must be a finite number of seconds, got {stamp!r}")
        if self._last is not None and stamp < self._last:
            raise ValueError(
                f"stamp {stamp} is older than the last one ({self._last}): out of order"
            )
        if self._start is None:
            self._start = float(stamp)
        self._last = float(stamp)
        state, ignored = self.scene(pose_, vel, crowd, self.step_of(stamp))
        if self.cfg.past_goal(state.robot_pos[0, 1]):
            return self._stop("inside" if self.cfg.task == "entry" else "outside", ignored)
        if state.step[0] >= self.cfg.max_steps:
            return self._stop("gave_up", ignored)
        which = self._crowd(state)
        self.policy.predict(self.policy.crowd_model, self.crowds[which])
        choice = self.policy.choose(self.world, state)
        action = int(choice.action[0])
        if len(self.crowds) > 1:
            self._predicted = [self._predict(w, state, action) for w in self.crowds]
        v_cabin, _ = self.world.motion(state.robot_heading, choice.action)
        map_v = self.door.vectors_to_map(v_cabin[0])
        if self.cfg.kinematics == "unicycle":
            linear, angular = (float(m) for m in self.world.moves[action % N_MOVES])
            base = (linear, 0.0)
        else:
            base = tuple(rotate(map_v, -float(pose_[2])))
            linear, angular = base[0], 0.0
        beep = action >= N_MOVES
        if beep:
            self.beeps.append(float(stamp))
        return Command(
            linear=linear,
            angular=angular,
            vx=float(base[0]),
            vy=float(base[1]),
            map_vx=float(map_v[0]),
            map_vy=float(map_v[1]),
            beep=beep,
            action=action,
            value=float(choice.score[0]),
            shielded=bool(choice.overridden[0]),
            status="entering" if self.cfg.task == "entry" else "exiting",
            ignored=ignored,
            crowd=which,
        )

    def _crowd(self, state: WorldState) -> int:
        """The crowd model to predict with now, after scoring the last decision's predictions
        against `state`'s people."""
        if self._predicted is not None:
            seen = state.human_pos[0][state.mask[0]]
            errors = [prediction_error(p, seen) for p in self._predicted]
            self.errors = self.forget * self.errors + np.array(errors)
        return int(np.argmin(self.errors))

    def _predict(self, world: World, state: WorldState, action: int) -> np.ndarray:
        """(K, 2) where `world`'s lookahead puts `state`'s people after `action`."""
        cfg = world.cfg
        seen = observed_state(state, self.policy.crowd_model, cfg.time_step, cfg.compliance)
        after, _ = world.step(seen, np.array([action]))
        return after.human_pos[0][after.mask[0]]

    def scene(
        self, pose: np.ndarray, velocity: np.ndarray, people: np.ndarray, step: int
    ) -> tuple[WorldState, int]:
        """The one-scene WorldState of these inputs in the cabin frame (the people inside the
        cabin, and for an exit those on the landing in front of it too; goals and beep state
        neutral: the crowd model fills them), and how many people stood elsewhere."""
        cabin_xy = self.door.points_to_cabin(people[:, :2])
        hx = self.cfg.cabin_width / 2
        near = -self.cfg.hall_depth if self.cfg.task == "exit" else 0.0
        inside = (
            (np.abs(cabin_xy[:, 0]) <= hx)
            & (cabin_xy[:, 1] >= near)
            & (cabin_xy[:, 1] <= self.cfg.cabin_depth)
        )
        n = int(inside.sum())
        slots = max(n, 1)
        human_pos = np.zeros((1, slots, 2))
        human_vel = np.zeros((1, slots, 2))
        human_radius = np.full((1, slots), self.cfg.human_radius)
        robot_xy = self.door.points_to_cabin(pose[:2])
        human_pos[0, :n] = outside_robot(
            cabin_xy[inside], people[inside, 4], robot_xy, self.cfg.robot_radius
        )
        human_vel[0, :n] = self.door.vectors_to_cabin(people[inside, 2:4])
        human_radius[0, :n] = people[inside, 4]
        mask = np.zeros((1, slots), dtype=np.bool_)
        mask[0, :n] = True
        state = WorldState(
            robot_pos=robot_xy[None],
            robot_vel=self.door.vectors_to_cabin(velocity)[None],
            robot_heading=np.array([self.door.yaw_to_cabin(float(pose[2]))]),
            step=np.array([step], dtype=np.int64),
            human_pos=human_pos,
            human_vel=human_vel,
            human_goal=human_pos.copy(),
            human_radius=human_radius,
            mask=mask,
            pending=np.zeros((1, slots, 2)),
            react_at=np.full((1, slots), np.inf),
            complies=mask.copy(),
        )
        return state, len(people) - n

    def _stop(self, status: str, ignored: int) -> Command:
        return Command(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, -1, 0.0, False, status, ignored)


def prediction_error(predicted: np.ndarray, seen: np.ndarray) -> float:
    """How far people seen at `seen` (N, 2) are from where a crowd model predicted them
    (K, 2), without knowing who is who: the mean over the seen of the distance to the nearest
    prediction (0 where either is empty)."""
    if len(predicted) == 0 or len(seen) == 0:
        return 0.0
    d = np.hypot(*(seen[:, None, :] - predicted[None, :, :]).transpose(2, 0, 1))
    return float(d.min(axis=1).mean())


def outside_robot(
    xy: np.ndarray, radius: np.ndarray, robot: np.ndarray, robot_radius: float
) -> np.ndarray:
    """(N, 2) people at `xy` with `radius`, each seen overlapping the robot's disc (at `robot`,
    `robot_radius`) moved straight away from its centre until it touches: a robot that is
    still driving has bumped into nobody, so an overlap is a sensing error (a partly hidden
    person placed at its nearer leg, noise), and planning from it would leave the shield no
    action that does not collide (one seen at the robot's very centre is put ahead of it in
    +x)."""
    away = xy - robot
    dist = np.hypot(away[:, 0], away[:, 1])
    touch = (robot_radius + radius) * (1 + 1e-9)
    over = dist < touch
    if not over.any():
        return xy
    unit = np.where(dist[:, None] > 1e-12, away / np.maximum(dist, 1e-12)[:, None], [1.0, 0.0])
    return np.where(over[:, None], robot + unit * touch[:, None], xy)


def _people(people: object) -> np.ndarray:
    """`people` as a finite (N, 5) float array with positive radii, or an error naming it."""
    try:
        out = np.asarray(people, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"people must be an (N, 5) array of {PEOPLE_COLUMNS}") from None
    if out.size == 0:
        return np.zeros((0, len(PEOPLE_COLUMNS)))
    if out.ndim != 2 or out.shape[1] != len(PEOPLE_COLUMNS):
        raise ValueError(f"people must be (N, 5) {PEOPLE_COLUMNS}, got shape {out.shape}")
    if not np.all(np.isfinite(out)):
        row = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
        raise ValueError(f"people row {row} is not finite: {out[row].tolist()}")
    if np.any(out[:, 4] <= 0):
        row = int(np.flatnonzero(out[:, 4] <= 0)[0])
        raise ValueError(f"people row {row} has radius {out[row, 4]}: radii must be > 0")
    return out
