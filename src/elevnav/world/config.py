"""The simulated elevator's config: `WorldConfig` (SPEC.md section 1), its checks and its
presets (`paper`, `metric`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from elevnav.config import ConfigError, check_field, check_types, from_dict, named_preset
from elevnav.world.crowd import RESPONSES
from elevnav.world.geometry import robot_position_problem
from elevnav.world.orca import OrcaParams

__all__ = [
    "ConfigError",
    "WorldConfig",
    "PRESETS",
    "KINEMATICS",
    "PLACEMENTS",
    "HUMAN_MOTIONS",
    "TASKS",
    "units_per_metre",
    "preset",
    "saved_world",
]

KINEMATICS = ("holonomic", "unicycle")
"""The robot drives `WorldConfig.kinematics` names."""
UNICYCLE_STEPS = ("turn-then-drive", "arc")
"""How a unicycle's move may carry it through a step (`WorldConfig.unicycle_step`)."""
MAX_STEPS = 100_000
"""The most steps an episode may have (time_limit / time_step)."""
HUMAN_MOTIONS = ("orca", "social-force")
"""How humans may walk (`WorldConfig.human_motion`)."""
PLACEMENTS = ("uniform", "door", "mixed")
"""The random crowds `WorldConfig.placement` names."""
TASKS = ("entry", "exit")
"""What the robot does (`WorldConfig.task`): get into the cabin, or out of it."""


@dataclass(frozen=True)
class WorldConfig:
    """The simulated elevator: cabin, humans, robot, beep response and reward (SPEC.md sec. 1)."""

    task: str = "entry"
    """`entry` (the paper's: from the landing into the cabin) or `exit`: the robot starts
    inside (`exit_start`) and succeeds wholly outside the door line (its centre at
    y <= -robot_radius), the mirror of entry's goal; people stand inside as for entry, the
    same rewards, the beep heard and answered the same way (the robot's corridor now runs
    toward the door). Not with `door_turn` or `reward_beep_free` (both judge the way in)."""
    cabin_width: float = 8.0
    """Cabin width; the cabin spans x in [-w/2, w/2]."""
    cabin_depth: float = 12.0
    """Cabin depth; the cabin spans y in [0, depth], the door on the front wall y = 0."""
    door_width: float = 8.0
    """Door width, centred on x = 0 (the `paper` preset opens the whole front)."""
    human_radius: float = 1.0
    """Radius of every human."""
    human_max_speed: float = 1.0
    """Humans' max speed."""
    human_motion: str = "orca"
    """How humans walk: `orca` (RVO2, CrowdNav's and the paper's) or `social-force` (Helbing
    and Molnar 1995 with their published parameters: elevnav.world.social_force), a crowd the
    models were not trained in."""
    crowd: tuple[int, int] = (5, 8)
    """The crowd sizes (min, max) this world is made for: the defaults of training (n drawn
    from them), evaluation (each size), the env and the demo (the largest)."""
    safety_space: float = 0.2
    """Smallest gap between humans (and to the walls) at placement; ORCA keeps it too."""
    placement: str = "uniform"
    """Random placement: `uniform` in the cabin, `door` (half the crowd near the door), or
    `mixed` (each scene one of the two, with probability 1/2)."""
    door_zone: float = 4.0
    """For `door` placement: that half stands within this distance of the door line (and
    people waiting on the landing, `landing_humans`, within it in front of the door)."""
    landing_humans: int = 0
    """For an exit: how many of a scene's people wait on the landing in front of the door
    (within `door_zone` of the door line, across the door's width) instead of standing in
    the cabin; they stay on the landing (the door line is a wall for people both ways), walk
    by ORCA and answer a beep as the others. A scene of n people has n - landing_humans in
    the cabin, so `crowd` counts both. Not with `social-force` people (their walls are the
    cabin's)."""
    placement_tries: int = 2000
    """Attempts per human before placement of a random crowd fails with an error."""
    time_step: float = 0.25
    """Simulation time step (s)."""
    neighbor_dist: float = 10.0
    """ORCA neighbour distance."""
    max_neighbors: int = 10
    """ORCA max neighbours."""
    time_horizon: float = 5.0
    """ORCA time horizon for other agents."""
    time_horizon_obst: float = 5.0
    """ORCA time horizon for walls."""
    yield_time_horizon_obst: float | None = 0.5
    """ORCA's wall horizon for a human that has responded to a beep; None: time_horizon_obst,
    the paper's crowd. With the paper's 5 s a human asked to step toward a side wall creeps
    (ORCA keeps its speed toward the wall below distance / horizon): the one dead ahead of
    the robot needs 5.75 s to leave the corridor. With 0.5 (the default: people step aside
    like people) it needs 2.0 s, the least at max speed 1 (`python experiments/step_aside.py`;
    E8 in docs/experiments.md). Humans that have not responded keep RVO2's horizons exactly."""
    robot_radius: float = 1.0
    """Robot radius; the goal is reached when the robot's centre passes y = robot_radius."""
    robot_v_pref: float = 1.0
    """Robot preferred speed: every move action drives at this speed."""
    robot_start: tuple[float, float] = (0.0, -3.0)
    """Robot start position (at rest) for entry."""
    exit_start: tuple[float, float] | None = None
    """Robot start position for exit; None: `robot_start` mirrored in the door line (inside,
    as far from the door as an entry starts outside it: the same way to go in the same time
    limit; the back of the cabin, e.g. (0, 10.8) in the paper world, needs a longer one)."""
    kinematics: str = "holonomic"
    """The robot's drive: `holonomic` (the paper's: any of 16 headings at v_pref, at once) or
    `unicycle` (differential drive, as a TurtleBot: it turns at most `robot_turn_rate`, then
    drives along its heading; see elevnav.world.geometry.unicycle_moves)."""
    unicycle_step: str = "turn-then-drive"
    """How a unicycle robot's move (speed v, turn rate w) moves it through a step:
    `turn-then-drive` (CrowdNav's: turn by w dt, then drive straight along the new heading)
    or `arc` (a differential drive at (v, w): the arc from the old heading to the new, whose
    chord is sinc(w dt / 2) v dt long, half-way turned). The collision check follows the
    chord; at a TurtleBot's full turn the arc bulges 3.7 mm from it (metric world)."""
    robot_turn_rate: float = 1.82
    """A unicycle robot's largest turn rate (rad/s; TurtleBot 3 Waffle: 1.82)."""
    robot_start_heading: float = math.pi / 2
    """The robot's heading at the start of an entry (rad from +x; pi / 2 faces the door,
    +y); an exit starts turned by pi (facing the door from inside, -y)."""
    hall_depth: float = 6.0
    """Depth of the landing in front of the door, y in [-hall_depth, 0]: a robot placed by a
    scenario must stand on the landing (or in the cabin); nothing bounds it during an episode."""
    robot_visible: bool = False
    """Whether humans see the robot as an ORCA agent (CrowdNav's invisible setting is False)."""
    time_limit: float = 9.0
    """Episode time limit T (s): the episode times out when t reaches T."""
    observe_time: bool = False
    """Whether the robot observes the time left, (T - t) / T, as its last feature. With it a
    timeout is part of the state's future, so training treats it as an ending (its reward
    in the targets, no bootstrap); without it (the paper's state) a timeout only truncates."""
    response: str = "lateral"
    """Beep response model: `lateral`, `radial` or `none` (see elevnav.world.crowd)."""
    hearing_range: float = 4.0
    """Humans farther than this from the robot do not hear a beep."""
    clearance: float = 0.2
    """Extra lateral clearance c a yielding human leaves beside the robot's corridor."""
    compliance: float = 1.0
    """Probability that a human heeds beeps (drawn once per human per episode)."""
    reaction_delay: float = 0.0
    """Seconds between a beep and the human's response."""
    door_turn: float = 0.0
    """Probability that a person (drawn once per person per episode) turns to the door when
    the robot arrives (its front reaches the door line) and walks to the door line in front
    of them, as someone meaning to get out would; a beep heard later asks them aside as it
    asks anyone. 0 (default): nobody does (a held-out crowd otherwise)."""
    reward_collision: float = -0.25
    """Reward when the robot collides (with a human or a wall)."""
    reward_timeout: float = -2.0
    """Reward on timeout."""
    reward_success: float = 10.0
    """Reward on success, plus (T - t) * reward_success_time."""
    reward_success_time: float = 0.15
    """Success bonus per second left."""
    discomfort_dist: float = 0.2
    """Gaps below this are uncomfortable: reward discomfort_base + d_t * discomfort_slope."""
    discomfort_base: float = -0.1
    """Discomfort reward at a zero gap."""
    discomfort_slope: float = 0.5
    """Discomfort reward slope per unit of gap (0.5 = d_t / 2, the paper's)."""
    reward_step: float = -0.01
    """Reward of any other step."""
    reward_beep: float = -0.1
    """Added to the reward of every step that beeps."""
    reward_beep_free: float | None = None
    """Added instead of reward_beep to a step that beeps where the way in is free (not
    blocked while nobody moves: `elevnav.world.reach`, on the places the step starts from);
    None: reward_beep everywhere (the paper's). Not the paper's: a beep priced by need."""
    gamma: float = 0.9
    """Discount per unit of time x v_pref: each step is discounted by gamma**(dt * v_pref)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                check_field(self, f.name, False, "must be finite")
        check_types(self)
        positive = (
            "cabin_width",
            "cabin_depth",
            "door_width",
            "human_radius",
            "human_max_speed",
            "time_step",
            "neighbor_dist",
            "time_horizon",
            "time_horizon_obst",
            "robot_radius",
            "robot_v_pref",
            "time_limit",
            "hearing_range",
            "hall_depth",
            "robot_turn_rate",
        )
        for name in positive:
            check_field(self, name, getattr(self, name) > 0, "must be > 0")
        for name in ("safety_space", "door_zone", "clearance", "reaction_delay", "discomfort_dist"):
            check_field(self, name, getattr(self, name) >= 0, "must be >= 0")
        check_field(
            self,
            "door_width",
            self.door_width <= self.cabin_width,
            f"must be <= cabin_width ({self.cabin_width})",
        )
        check_field(
            self,
            "yield_time_horizon_obst",
            self.yield_time_horizon_obst is None or self.yield_time_horizon_obst > 0,
            "must be > 0 (or null: time_horizon_obst)",
        )
        check_field(
            self,
            "max_neighbors",
            self.max_neighbors >= 1,
            "must be >= 1 (with 0, ORCA lets humans walk through each other)",
        )
        check_field(
            self,
            "door_width",
            self.door_width > 2 * self.robot_radius,
            f"must be wider than the robot (2 x robot_radius = {2 * self.robot_radius})",
        )
        check_field(
            self,
            "crowd",
            0 <= self.crowd[0] <= self.crowd[1],
            "must be (min, max) with 0 <= min <= max",
        )
        check_field(self, "placement_tries", self.placement_tries >= 1, "must be >= 1")

        check_field(
            self, "placement", self.placement in PLACEMENTS, f"must be one of {list(PLACEMENTS)}"
        )
        check_field(
            self,
            "kinematics",
            self.kinematics in KINEMATICS,
            f"must be one of {list(KINEMATICS)}",
        )
        check_field(
            self,
            "unicycle_step",
            self.unicycle_step in UNICYCLE_STEPS,
            f"must be one of {list(UNICYCLE_STEPS)}",
        )
        check_field(
            self, "robot_start_heading", math.isfinite(self.robot_start_heading), "must be finite"
        )
        check_field(
            self, "response", self.response in RESPONSES, f"must be one of {list(RESPONSES)}"
        )
        check_field(
            self,
            "human_motion",
            self.human_motion in HUMAN_MOTIONS,
            f"must be one of {list(HUMAN_MOTIONS)}",
        )
        check_field(self, "compliance", 0.0 <= self.compliance <= 1.0, "must be in [0, 1]")
        check_field(self, "door_turn", 0.0 <= self.door_turn <= 1.0, "must be in [0, 1]")
        check_field(self, "gamma", 0.0 < self.gamma <= 1.0, "must be in (0, 1]")
        check_field(self, "task", self.task in TASKS, f"must be one of {list(TASKS)}")
        check_field(self, "landing_humans", self.landing_humans >= 0, "must be >= 0")
        if self.landing_humans:
            check_field(self, "landing_humans", self.task == "exit", "needs task = 'exit'")
            check_field(
                self,
                "landing_humans",
                self.human_motion == "orca",
                "needs human_motion = 'orca' (social-force walls are the cabin's)",
            )
            check_field(
                self,
                "crowd",
                self.crowd[0] >= self.landing_humans,
                f"must count the landing_humans ({self.landing_humans}) in every scene",
            )
        if self.task == "exit":
            for name in ("door_turn", "reward_beep_free"):
                check_field(
                    self,
                    name,
                    getattr(self, name) in (0.0, None),
                    "judges the way in: not with task = 'exit'",
                )
        problem = robot_position_problem(self, self.start)
        start = "robot_start" if self.task == "entry" else "exit_start"
        check_field(self, start, problem is None, f"is invalid: {problem}")
        steps = self.time_limit / self.time_step
        check_field(
            self,
            "time_limit",
            abs(steps - round(steps)) < 1e-9,
            f"must be a whole number of time steps ({self.time_step})",
        )
        check_field(
            self,
            "time_limit",
            1 <= steps <= MAX_STEPS,
            f"must be 1 to {MAX_STEPS} time steps ({self.time_step} s each)",
        )
        for name in ("robot_v_pref", "human_max_speed"):
            check_field(
                self,
                name,
                getattr(self, name) * self.time_step <= self.cabin_depth,
                f"must not carry anyone further than the cabin's depth ({self.cabin_depth}) "
                f"in one step of {self.time_step} s",
            )

    @property
    def goal_dir(self) -> float:
        """Which way along y the goal lies: +1 for entry (into the cabin), -1 for exit."""
        return 1.0 if self.task == "entry" else -1.0

    @property
    def goal_y(self) -> float:
        """The goal line: the robot succeeds when its centre reaches it (y >= goal_y for
        entry, y <= goal_y for exit: its body wholly past the door line)."""
        return self.goal_dir * self.robot_radius

    def past_goal(self, y: float) -> bool:
        """Whether a robot centred at height y has reached the goal line."""
        return bool((y - self.goal_y) * self.goal_dir >= 0.0)

    @property
    def start(self) -> tuple[float, float]:
        """Where the robot starts: `robot_start` for entry; for exit `exit_start`, else
        `robot_start` mirrored in the door line."""
        if self.task == "entry":
            return self.robot_start
        if self.exit_start is not None:
            return self.exit_start
        return (self.robot_start[0], -self.robot_start[1])

    @property
    def start_heading(self) -> float:
        """The robot's heading at the start: facing the door from its side."""
        return (
            self.robot_start_heading if self.task == "entry" else self.robot_start_heading - math.pi
        )

    @property
    def max_steps(self) -> int:
        """Steps in a full episode: time_limit / time_step."""
        return int(round(self.time_limit / self.time_step))

    @property
    def orca(self) -> OrcaParams:
        """The ORCA parameters every agent (human or ORCA robot) uses."""
        return OrcaParams(
            self.time_step,
            self.neighbor_dist,
            self.max_neighbors,
            self.time_horizon,
            self.time_horizon_obst,
        )

    @property
    def discount(self) -> float:
        """Per-step discount gamma ** (time_step * robot_v_pref)."""
        return self.gamma ** (self.time_step * self.robot_v_pref)


PRESETS: dict[str, WorldConfig] = {
    "paper": WorldConfig(),
    # The paper's real elevator (sec. V-C) in metres: a 1.5 m x 2.0 m cabin with a 0.9 m door,
    # shoulder-width humans (radius 0.25 m) walking at up to 0.5 m/s, and a TurtleBot3 Waffle Pi
    # (differential drive, footprint radius about 0.2 m, top speed 0.26 m/s, 1.82 rad/s)
    # starting three radii before the door. 1 to 4 people: 5 fit only uniformly placed, with the
    # door blocked in 47 % of cases, 6 in 82 %, 7 never (`python experiments/metric_world.py`).
    # gamma 0.667 keeps the paper's discount per step: 0.667 ** (0.25 * 0.26) = 0.9 ** 0.25.
    "metric": WorldConfig(
        cabin_width=1.5,
        cabin_depth=2.0,
        door_width=0.9,
        human_radius=0.25,
        human_max_speed=0.5,
        crowd=(1, 4),
        safety_space=0.05,
        door_zone=0.6,
        neighbor_dist=2.0,
        time_horizon=2.0,
        time_horizon_obst=2.0,
        robot_radius=0.2,
        robot_v_pref=0.26,
        kinematics="unicycle",
        robot_start=(0.0, -0.6),
        hall_depth=1.2,
        hearing_range=1.5,
        clearance=0.05,
        discomfort_dist=0.05,
        discomfort_slope=2.0,
        gamma=0.667,
        # Beeped people still creep here (clear of the corridor after 5.75 s; with 0.2 they
        # would need 1.0 s: `python experiments/step_aside.py --preset metric`): the shipped
        # metric models (E2) were trained so, and 0.2 waits for their retraining.
        yield_time_horizon_obst=None,
    ),
}

SAVED_WORLD_BASE = WorldConfig(yield_time_horizon_obst=None)
"""What a saved world (a model file's, an ONNX export's) means by a field it lacks: the
value that field had before it was added or its default changed, so an older model keeps
the world it was trained in (one from before people stepped aside keeps the paper's crowd)."""


def saved_world(data: dict[str, Any], where: str) -> WorldConfig:
    """The world a model file or an export recorded (`to_dict` of it), missing fields from
    SAVED_WORLD_BASE; a bad field raises ConfigError naming `where`."""
    return from_dict(WorldConfig, data, base=SAVED_WORLD_BASE, where=where)


def units_per_metre(cfg: WorldConfig) -> float:
    """The world's length unit in metres' terms: 4 in the paper world (people of radius 1
    for shoulder-width people of 0.25 m), 1 in the metric world; what sensing, noise and the
    social force's published parameters are scaled by."""
    return 4.0 if cfg.human_radius > 0.5 else 1.0


def preset(name: str, **overrides: Any) -> WorldConfig:
    """The named world preset (`paper` or `metric`) with keyword overrides applied."""
    return named_preset(PRESETS, name, "preset", **overrides)
