"""Scenarios: where the humans stand and where the robot starts.

A scenario is random (`random_scenario`: n humans placed without overlap, `uniform`, `door`
or `mixed` placement) or explicit, from the JSON form of SPEC.md section 5::

    {"preset": "paper", "humans": [[x, y], ...], "robot": [x, y]}

`robot` and `preset` are optional (the robot then starts where the preset says). A file may hold
one scenario or a list of them. Explicit scenarios are validated against the world config and a
bad entry is named in the error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from elevnav.io import read_json
from elevnav.world.config import WorldConfig
from elevnav.world.geometry import human_bounds, landing_bounds, robot_position_problem

__all__ = [
    "Scenario",
    "ScenarioError",
    "random_scenario",
    "parse_scenario",
    "load_scenarios",
    "validate_scenario",
]

_KEYS = {"preset", "humans", "robot"}
RESTARTS = 50
"""Whole-crowd restarts before random placement gives up."""
CHUNK = 64
"""Candidate positions drawn at once."""


class ScenarioError(ValueError):
    """A scenario is invalid; the message names the bad entry."""


@dataclass(frozen=True)
class Scenario:
    """Human positions (n, 2), the robot's start (2,), and the preset it was written for."""

    humans: np.ndarray
    robot: np.ndarray
    preset: str | None = None

    def __post_init__(self) -> None:
        for name, shape in (("humans", (-1, 2)), ("robot", (2,))):
            value = getattr(self, name)
            try:
                array = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise ScenarioError(f"Scenario.{name} must be numbers, got {value!r}") from None
            if array.size == 0 and name == "humans":
                array = array.reshape(0, 2)
            if array.ndim != len(shape) or array.shape[-1] != shape[-1]:
                want = "(n, 2) x, y rows" if name == "humans" else "(2,) x, y"
                raise ScenarioError(f"Scenario.{name} must be {want}, got shape {array.shape}")
            if not np.isfinite(array).all():
                raise ScenarioError(f"Scenario.{name} must be finite, got {array.tolist()}")
            object.__setattr__(self, name, array)

    def to_json(self) -> dict[str, Any]:
        """The scenario in its JSON form."""
        out: dict[str, Any] = {"humans": self.humans.tolist(), "robot": self.robot.tolist()}
        if self.preset is not None:
            out = {"preset": self.preset, **out}
        return out


def random_scenario(
    cfg: WorldConfig, n: int, rng: np.random.Generator, standing: np.ndarray | None = None
) -> Scenario:
    """n humans placed at random without overlap, each at least `safety_space` from the others
    and from the walls (and, for an exit, from the robot in the cabin); with `door` placement
    the first ceil(n / 2) in the cabin stand within `door_zone` of the door line; `mixed`
    draws one of the two per scene, each with probability 1/2. The last `landing_humans` of
    them wait on the landing, within `door_zone` of the door line in front of the door.
    `standing` (M, 2): people already there, kept where they stand (first in the scenario)
    while the n new ones keep clear of them. Fails with a clear error when the crowd cannot
    be placed in `placement_tries` attempts per human and RESTARTS restarts of the crowd."""
    if n < 0:
        raise ScenarioError(f"the number of humans must be >= 0, got {n}")
    n_landing = cfg.landing_humans
    if n < n_landing:
        raise ScenarioError(
            f"{n} humans cannot include the landing_humans = {n_landing} waiting outside"
        )
    s = cfg.safety_space
    r = cfg.human_radius
    x0, x1, y0, y1 = human_bounds(cfg, s)
    n_cabin = n - n_landing
    if n_cabin and (x0 > x1 or y0 > y1):
        raise ScenarioError(
            f"a human of radius {r} with gap {s} does not fit in a "
            f"{cfg.cabin_width} x {cfg.cabin_depth} cabin"
        )
    min_dist_sq = (2 * r + s) ** 2
    placement = cfg.placement
    if placement == "mixed":
        placement = "door" if rng.random() < 0.5 else "uniform"
    n_door = math.ceil(n_cabin / 2) if placement == "door" else 0
    y_door = min(y1, cfg.door_zone)
    if n_door and y_door < y0:
        raise ScenarioError(
            f"door_zone = {cfg.door_zone} leaves no room for a human of radius {r} by the door"
        )
    # Each human's box: (x0, x1, y0, y1) of its centre.
    boxes = [(x0, x1, y0, y_door if i < n_door else y1) for i in range(n_cabin)]
    if n_landing:
        lx0, lx1, ly0, ly1 = landing_bounds(cfg, s)
        half = cfg.door_width / 2
        box = (max(lx0, -half), min(lx1, half), max(ly0, -cfg.door_zone), ly1)
        if box[0] > box[1] or box[2] > box[3]:
            raise ScenarioError(
                f"door_zone = {cfg.door_zone} leaves no room on the landing for a human of "
                f"radius {r} in front of the door"
            )
        boxes += [box] * n_landing
    robot = np.array(cfg.start, dtype=float)
    # An exit's robot stands in the cabin: the crowd keeps the safety gap from it too.
    robot_gap_sq = (r + cfg.robot_radius + s) ** 2 if cfg.task == "exit" else 0.0
    kept = np.zeros((0, 2)) if standing is None else np.asarray(standing, dtype=float)
    if kept.ndim != 2 or kept.shape[1] != 2 or not np.isfinite(kept).all():
        raise ScenarioError(f"standing must be finite (M, 2) x, y rows, got shape {kept.shape}")
    m = len(kept)
    for _restart in range(RESTARTS):
        placed = np.concatenate([kept, np.empty((n, 2))])
        for i, (bx0, bx1, by0, by1) in enumerate(boxes, start=m):
            # Candidates in chunks: the first that keeps its distance from everyone placed.
            for start in range(0, cfg.placement_tries, CHUNK):
                k = min(CHUNK, cfg.placement_tries - start)
                cand = np.stack([rng.uniform(bx0, bx1, k), rng.uniform(by0, by1, k)], 1)
                d = cand[:, None, :] - placed[None, :i]
                clear = np.all(np.einsum("cik,cik->ci", d, d) >= min_dist_sq, 1)
                clear &= ((cand - robot) ** 2).sum(1) >= robot_gap_sq
                ok = np.flatnonzero(clear)
                if ok.size:
                    placed[i] = cand[ok[0]]
                    break
            else:
                break
        else:
            return Scenario(humans=placed, robot=robot)
    raise ScenarioError(
        f"could not place {n} humans of radius {r} with gap {s} in a {cfg.cabin_width} x "
        f"{cfg.cabin_depth} cabin ({placement} placement) after {cfg.placement_tries} "
        f"tries per human and {RESTARTS} restarts; use fewer humans"
    )


def validate_scenario(scenario: Scenario, cfg: WorldConfig, preset: str | None = None) -> None:
    """Raise ScenarioError if a human overlaps a wall or another human, or the robot is off
    the floor, in a wall, past the goal, or on a human."""
    if scenario.preset is not None and preset is not None and scenario.preset != preset:
        raise ScenarioError(
            f"scenario was written for preset {scenario.preset!r}, the world is {preset!r}"
        )
    if scenario.preset is not None and preset is None:
        _check_preset_geometry(scenario.preset, cfg)
    humans = scenario.humans
    r = cfg.human_radius
    tol = 1e-9
    for i, (x, y) in enumerate(humans):
        # An exit's people may wait on the landing (outside the door line) too.
        outside = cfg.task == "exit" and y < 0
        x0, x1, y0, y1 = (landing_bounds if outside else human_bounds)(cfg)
        if not (x0 - tol <= x <= x1 + tol and y0 - tol <= y <= y1 + tol):
            where = "on the landing" if outside else "in the cabin"
            raise ScenarioError(
                f"human {i} at {[float(x), float(y)]} overlaps a wall: a human of radius {r} "
                f"{where} needs x in [{x0}, {x1}] and y in [{y0}, {y1}]"
            )
    for i in range(len(humans)):
        for j in range(i + 1, len(humans)):
            d = float(np.hypot(*(humans[i] - humans[j])))
            if d < 2 * r + cfg.safety_space - tol:
                raise ScenarioError(
                    f"humans {i} and {j} stand too close: centres {d:.3g} apart, radius {r} "
                    f"each and a gap of at least safety_space = {cfg.safety_space}"
                )
    problem = robot_position_problem(cfg, (float(scenario.robot[0]), float(scenario.robot[1])))
    if problem is not None:
        raise ScenarioError(f"robot {problem}")
    for i, h in enumerate(humans):
        d = float(np.hypot(*(h - scenario.robot)))
        if d < r + cfg.robot_radius - tol:
            raise ScenarioError(f"robot at {scenario.robot.tolist()} overlaps human {i}")


GEOMETRY = ("cabin_width", "cabin_depth", "human_radius", "robot_radius")
"""The fields a scenario's positions are written in: its preset and the world must agree."""


def _check_preset_geometry(name: str, cfg: WorldConfig) -> None:
    from elevnav.world.config import PRESETS

    if name not in PRESETS:
        raise ScenarioError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    differ = [f for f in GEOMETRY if getattr(PRESETS[name], f) != getattr(cfg, f)]
    if differ:
        raise ScenarioError(
            f"scenario was written for preset {name!r}, but the world's "
            + ", ".join(
                f"{f} = {getattr(cfg, f)} (not {getattr(PRESETS[name], f)})" for f in differ
            )
        )


def _point(value: Any, what: str) -> np.ndarray:
    ok = (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        and all(math.isfinite(v) for v in value)
    )
    if not ok:
        raise ScenarioError(f"{what} must be a pair of finite numbers [x, y], got {value!r}")
    return np.array(value, dtype=float)


def parse_scenario(
    data: Any, cfg: WorldConfig, preset: str | None = None, where: str = "scenario"
) -> Scenario:
    """A validated Scenario from its JSON form (a dict)."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{where} must be an object, got {type(data).__name__}")
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r}; known keys: {sorted(_KEYS)}")
    if "humans" not in data:
        raise ScenarioError(f"{where}: missing key 'humans'")
    if not isinstance(data["humans"], list):
        raise ScenarioError(f"{where}.humans must be a list of [x, y] pairs")
    humans = np.array(
        [_point(h, f"{where}.humans[{i}]") for i, h in enumerate(data["humans"])], dtype=float
    ).reshape(-1, 2)
    robot = (
        _point(data["robot"], f"{where}.robot")
        if "robot" in data
        else np.array(cfg.start, dtype=float)
    )
    name = data.get("preset")
    if name is not None and not isinstance(name, str):
        raise ScenarioError(f"{where}.preset must be a string, got {name!r}")
    scenario = Scenario(humans=humans, robot=robot, preset=name)
    try:
        validate_scenario(scenario, cfg, preset)
    except ScenarioError as err:
        raise ScenarioError(f"{where}: {err}") from None
    return scenario


def load_scenarios(path: str | Path, cfg: WorldConfig, preset: str | None = None) -> list[Scenario]:
    """Every scenario in a JSON file holding one scenario or a list of them."""
    path = Path(path)
    try:
        data = read_json(path, "scenario file")
    except ValueError as err:
        raise ScenarioError(str(err)) from None
    items = data if isinstance(data, list) else [data]
    if not items:
        raise ScenarioError(f"{path} holds no scenario (an empty list)")
    return [
        parse_scenario(item, cfg, preset, where=f"{path.name}[{i}]") for i, item in enumerate(items)
    ]
