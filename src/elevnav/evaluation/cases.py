"""Which cases an evaluation runs, and running them.

Test cases come from the `test` seed range (development: every choice is made on these) or the
`final` one (untouched: scored once per shipped model by experiments/final.py), both disjoint
from imitation, training and validation cases; each crowd size n has its own cases: episode i
with n humans is seeded by (seed, split, n * 1_000_000 + i). A `Job` is a slice of an
evaluation, the unit a Ray task runs (`elevnav.evaluation.distributed`).
"""

from __future__ import annotations

from typing import NamedTuple

from elevnav.policies.base import Policy
from elevnav.rollout import Episode, episode_scenario, run_episodes
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import World
from elevnav.world.scenarios import Scenario

__all__ = [
    "SPLITS",
    "case_indices",
    "case_scenarios",
    "run_test_cases",
    "run_validation_cases",
    "Job",
    "make_jobs",
    "run_job",
]

SPLITS = ("test", "final")
"""The case streams: `test` (development) and `final` (untouched: scored once per shipped
model by experiments/final.py)."""


def case_indices(humans: int, episodes: int, first: int = 0) -> range:
    """The episode indices of test cases `first`..`first + episodes - 1` with `humans` humans."""
    start = humans * 1_000_000 + first
    return range(start, start + episodes)


def case_scenarios(cfg: WorldConfig, humans: int, episodes: int, seed: int) -> list[Scenario]:
    """The scenarios of the first `episodes` test cases with `humans` humans (seed `seed`)."""
    return [episode_scenario(seed, "test", i, cfg, humans) for i in case_indices(humans, episodes)]


def run_test_cases(
    policy: Policy,
    cfg: WorldConfig,
    humans: int,
    episodes: int,
    seed: int,
    num_envs: int = 32,
    n_max: int | None = None,
    record: bool = False,
    first: int = 0,
    on_episode=None,
    split: str = "test",
) -> list[Episode]:
    """Test cases `first`..`first + episodes - 1` with `humans` humans of `split` (`test` or
    `final`), run by `policy`."""
    indices = case_indices(humans, episodes, first)
    return _run(policy, cfg, humans, indices, seed, split, num_envs, n_max, record, on_episode)


def run_validation_cases(
    policy: Policy,
    cfg: WorldConfig,
    humans: int,
    episodes: int,
    seed: int,
    num_envs: int = 32,
    n_max: int | None = None,
    first: int = 0,
    every: int = 1,
) -> list[Episode]:
    """Validation cases `first`, `first + every`, ... below `episodes`, with `humans` humans:
    a training run validates on the first `val_episodes` of them."""
    indices = range(first, episodes, every)
    return _run(policy, cfg, humans, indices, seed, "validation", num_envs, n_max)


def _run(
    policy: Policy,
    cfg: WorldConfig,
    humans: int,
    indices: range,
    seed: int,
    phase: str,
    num_envs: int,
    n_max: int | None,
    record: bool = False,
    on_episode=None,
) -> list[Episode]:
    """The episodes `indices` of `phase` with `humans` humans each, run by `policy`."""
    n_max = n_max or max(humans, 1)
    return run_episodes(
        World(cfg),
        policy,
        indices,
        seed,
        phase,
        (humans, humans),
        n_max,
        num_envs,
        record=record,
        on_episode=on_episode,
    )


class Job(NamedTuple):
    """A slice of an evaluation: test cases first..first+cases-1 with `humans` humans, or
    (humans = -1) the scenarios first..first+cases-1."""

    humans: int
    first: int
    cases: int


def run_job(
    policy: Policy,
    cfg: WorldConfig,
    job: Job,
    seed: int,
    num_envs: int,
    n_max: int,
    scenarios: list[Scenario] | None,
    on_episode=None,
    split: str = "test",
) -> list[Episode]:
    if job.humans < 0:
        assert scenarios is not None
        k = range(job.first, job.first + job.cases)
        return run_episodes(
            World(cfg),
            policy,
            k,
            seed,
            split,
            (0, 0),
            n_max,
            num_envs,
            scenarios=[scenarios[i] for i in k],
            on_episode=on_episode,
        )
    return run_test_cases(
        policy,
        cfg,
        job.humans,
        job.cases,
        seed,
        num_envs,
        n_max,
        first=job.first,
        on_episode=on_episode,
        split=split,
    )


def make_jobs(
    humans: list[int], episodes: int, scenarios: list[Scenario] | None, size: int
) -> list[Job]:
    rows = [(-1, len(scenarios))] if scenarios is not None else [(n, episodes) for n in humans]
    return [
        Job(n, first, min(size, total - first))
        for n, total in rows
        for first in range(0, total, size)
    ]
