"""The metrics of finished episodes: one table (`CrowdResult`'s fields: each metric's name,
meaning, how it comes from the episodes and its range), one `CrowdResult` per crowd size
(`summarize`), and the same over several training seeds (`over_seeds`). A new metric is one
field of `CrowdResult`."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from elevnav.rollout import Episode
from elevnav.stats import UNBOUNDED, mean_ci95
from elevnav.world.config import WorldConfig

__all__ = [
    "CrowdResult",
    "summarize",
    "METRICS",
    "RATE",
    "COUNT",
    "SEED_METRICS",
    "over_seeds",
    "metric_ci95",
]

RATE = (0.0, 1.0)
"""The range of a fraction of episodes."""
COUNT = (0.0, math.inf)
"""The range of a time, a length or a count: never negative."""

Of = Callable[[list[Episode], WorldConfig], float]


def _metric(of: Of, bounds: tuple[float, float] = UNBOUNDED, default: float = 0.0) -> Any:
    """A `CrowdResult` field: the metric `of(episodes, test world)` with its range `bounds`
    (where an interval over seeds stops)."""
    return field(default=default, metadata={"of": of, "bounds": bounds})


def _share(hit: Callable[[Episode], bool]) -> Of:
    """The fraction of episodes for which `hit` holds."""
    return lambda eps, cfg: sum(map(hit, eps)) / len(eps)


def _mean(value: Callable[[Episode], float]) -> Of:
    """The mean of `value` over the episodes."""
    return lambda eps, cfg: float(np.mean([value(e) for e in eps]))


def _cause(cause: str) -> Of:
    return _share(lambda e: e.cause == cause)


def _reward(eps: list[Episode], cfg: WorldConfig) -> float:
    return float(np.mean([e.discounted_return(cfg.discount) for e in eps]))


def _success_time(eps: list[Episode], cfg: WorldConfig) -> float:
    times = [e.steps * cfg.time_step for e in eps if e.event == "success"]
    return float(np.mean(times)) if times else math.nan


def _closest(eps: list[Episode], cfg: WorldConfig) -> float:
    return float(np.mean([e.min_gap for e in eps if np.isfinite(e.min_gap)] or [np.nan]))


def _override_steps(eps: list[Episode]) -> np.ndarray:
    return np.array([s for e in eps for s in e.overrides], dtype=np.int64)


def _overrides(eps: list[Episode], cfg: WorldConfig) -> float:
    return 1000.0 * len(_override_steps(eps)) / max(1, sum(e.steps for e in eps))


def _overrides_at_limit(eps: list[Episode], cfg: WorldConfig) -> float:
    steps = _override_steps(eps)
    return float(np.mean(steps == cfg.max_steps - 1)) if len(steps) else math.nan


@dataclass
class CrowdResult:
    """The metrics of one crowd size (rates are fractions; time in seconds, successes only)."""

    humans: int
    episodes: int
    success: float = _metric(_share(lambda e: e.event == "success"), RATE)
    collision: float = _metric(_share(lambda e: e.event == "collision"), RATE)
    timeout: float = _metric(_share(lambda e: e.event == "timeout"), RATE)
    time: float = _metric(_success_time, COUNT)
    """Mean time to the goal of the successes (undefined where none)."""
    reward: float = _metric(_reward)
    """Mean discounted return from the start."""
    beeps: float = _metric(_mean(lambda e: e.beeps), COUNT)
    human_displacement: float = _metric(_mean(lambda e: e.human_displacement), COUNT)
    """Mean summed distance of the people from where they started, at the end."""
    closest_approach: float = _metric(_closest)
    """Mean over episodes of the smallest gap between the robot and a person."""
    path_length: float = _metric(_mean(lambda e: e.path_length), COUNT)
    collision_last_step: float = _metric(_cause("last_step"), RATE)
    """Collisions in the step the time limit ends (a crash chosen over a timeout)."""
    collision_wall: float = _metric(_cause("wall"), RATE)
    """Collisions with a wall (other than at the last step)."""
    collision_robot: float = _metric(_cause("robot"), RATE)
    """The robot drove into a human standing where the step began."""
    collision_human: float = _metric(_cause("human"), RATE)
    """A human walked into the robot (the robot's move alone would have been clear)."""
    close_001: float = _metric(_share(lambda e: e.min_gap < 0.01), RATE)
    """Episodes whose closest approach to a person fell below 0.01 of the world's length
    unit (1 cm in the metric world), collisions included."""
    close_005: float = _metric(_share(lambda e: e.min_gap < 0.05), RATE)
    """The same below 0.05 (5 cm in the metric world)."""
    overrides: float = _metric(_overrides, COUNT)
    """Decisions whose best action the shield (or the beep gate) overrode, per 1000."""
    overrides_at_limit: float = _metric(_overrides_at_limit, RATE, math.nan)
    """The share of those taken in the step the time limit ends (undefined where none)."""


METRICS: dict[str, dict[str, Any]] = {
    f.name: dict(f.metadata) for f in fields(CrowdResult) if "of" in f.metadata
}
"""Each metric's `of` (episodes, test world -> value) and `bounds`, in `CrowdResult`'s order."""


def summarize(humans: int, episodes: list[Episode], cfg: WorldConfig) -> CrowdResult:
    """The paper's metrics (and ours) over finished episodes."""
    if not episodes:
        raise ValueError("no episodes to summarize (zero test cases or an empty scenario list)")
    values = {name: m["of"](episodes, cfg) for name, m in METRICS.items()}
    return CrowdResult(humans=humans, episodes=len(episodes), **values)


def metric_ci95(metric: str, values: list[float]) -> tuple[float, list[float]]:
    """`mean_ci95` of a named metric's values, cut to its bounds (none for a name outside
    METRICS, e.g. a run's minutes)."""
    return mean_ci95(values, METRICS.get(metric, {}).get("bounds", UNBOUNDED))


SEED_METRICS = ("success", "collision", "timeout", "time", "beeps", "reward")
"""What `over_seeds` reports."""


def over_seeds(per_seed: list[list[CrowdResult]]) -> list[dict[str, Any]]:
    """Results of several training seeds on the same test cases (one list of crowd sizes per
    seed) as one row per crowd size: each of SEED_METRICS as its mean over the seeds, its 95 %
    interval (Student's t; rates within [0, 1]) and its value for each seed."""
    rows = []
    for sizes in zip(*per_seed):
        row: dict[str, Any] = {"humans": sizes[0].humans, "seeds": len(sizes)}
        for m in SEED_METRICS:
            values = [getattr(r, m) for r in sizes]
            row[m], row[f"{m}_ci95"] = metric_ci95(m, values)
            row[f"{m}_by_seed"] = values
        rows.append(row)
    return rows
