"""The metrics of finished episodes: one `CrowdResult` per crowd size (`summarize`), and the
same over several training seeds (`over_seeds`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from elevnav.rollout import Episode
from elevnav.stats import metric_ci95
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import COLLISION_CAUSES

__all__ = ["CrowdResult", "summarize", "SEED_METRICS", "over_seeds"]


@dataclass
class CrowdResult:
    """The metrics of one crowd size (rates are fractions; time in seconds, successes only)."""

    humans: int
    episodes: int
    success: float
    collision: float
    timeout: float
    time: float
    reward: float
    beeps: float
    human_displacement: float
    closest_approach: float
    path_length: float
    collision_last_step: float = 0.0
    """Collisions in the step the time limit ends (a crash chosen over a timeout)."""
    collision_wall: float = 0.0
    """Collisions with a wall (other than at the last step)."""
    collision_robot: float = 0.0
    """The robot drove into a human standing where the step began."""
    collision_human: float = 0.0
    """A human walked into the robot (the robot's move alone would have been clear)."""
    close_001: float = 0.0
    """Episodes whose closest approach to a person fell below 0.01 of the world's length
    unit (1 cm in the metric world), collisions included."""
    close_005: float = 0.0
    """The same below 0.05 (5 cm in the metric world)."""
    overrides: float = 0.0
    """Decisions whose best action the shield (or the beep gate) overrode, per 1000."""
    overrides_at_limit: float = float("nan")
    """The share of those taken in the step the time limit ends (undefined where none)."""


def summarize(humans: int, episodes: list[Episode], cfg: WorldConfig) -> CrowdResult:
    """The paper's metrics (and ours) over finished episodes."""
    events = [e.event for e in episodes]
    n = len(episodes)
    if n == 0:
        raise ValueError("no episodes to summarize (zero test cases or an empty scenario list)")
    times = [e.steps * cfg.time_step for e in episodes if e.event == "success"]
    steps = np.array([s for e in episodes for s in e.overrides], dtype=np.int64)
    return CrowdResult(
        humans=humans,
        episodes=n,
        success=events.count("success") / n,
        collision=events.count("collision") / n,
        timeout=events.count("timeout") / n,
        time=float(np.mean(times)) if times else float("nan"),
        reward=float(np.mean([e.discounted_return(cfg.discount) for e in episodes])),
        beeps=float(np.mean([e.beeps for e in episodes])),
        human_displacement=float(np.mean([e.human_displacement for e in episodes])),
        closest_approach=float(
            np.mean([e.min_gap for e in episodes if np.isfinite(e.min_gap)] or [np.nan])
        ),
        path_length=float(np.mean([e.path_length for e in episodes])),
        **{f"collision_{c}": sum(e.cause == c for e in episodes) / n for c in COLLISION_CAUSES},
        close_001=sum(e.min_gap < 0.01 for e in episodes) / n,
        close_005=sum(e.min_gap < 0.05 for e in episodes) / n,
        overrides=1000.0 * len(steps) / max(1, sum(e.steps for e in episodes)),
        overrides_at_limit=float(np.mean(steps == cfg.max_steps - 1)) if len(steps) else np.nan,
    )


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
