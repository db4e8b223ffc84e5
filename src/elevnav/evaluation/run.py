"""`evaluate`: a policy's metrics per crowd size on test cases, here or on Ray (the package's
other modules put together; see `elevnav.evaluation`)."""

from __future__ import annotations

import sys

import numpy as np

from elevnav.evaluation.cases import SPLITS, make_jobs, run_job
from elevnav.evaluation.metrics import CrowdResult, summarize
from elevnav.evaluation.rule import Rule, apply_rule
from elevnav.policies import BASELINES, ValuePolicy, load_policy_or_baseline
from elevnav.policies.base import Policy
from elevnav.rollout import Episode
from elevnav.world.config import WorldConfig
from elevnav.world.scenarios import Scenario

__all__ = ["evaluate", "SENSES"]

SENSES = ("truth", "lidar", "noisy", "noisy-tracked")
"""How an evaluated policy knows the people: the simulator's, its lidar's, or the
simulator's with noise (`--sense`; elevnav.robot.senses)."""


def evaluate(
    policy: Policy | str,
    cfg: WorldConfig,
    humans: list[int],
    episodes: int,
    seed: int,
    num_envs: int = 32,
    scenarios: list[Scenario] | None = None,
    progress: bool = True,
    workers: int | None = None,
    address: str | None = None,
    shield: bool = True,
    search: tuple[int, int | None] | None = None,
    lookahead_model: str | None = None,
    shield_margin: float | None = None,
    model_set: tuple[str, ...] = (),
    sense: str = "truth",
    split: str = "test",
    crowds: tuple[tuple[str, ...], ...] = (),
    shield_hold: bool | None = None,
) -> list[CrowdResult]:
    """Metrics of `policy` per crowd size in `humans` (or over `scenarios`, one row), on the
    cases of `split`: `test` (development: every choice is made on these) or `final` (a case
    stream no experiment reads; `experiments/final.py` scores each shipped model on it once).
    `sense="lidar"` drives a model file through a Navigator that sees the people by the
    simulated lidar, detector and tracker (`elevnav.robot.senses`), one robot at a time,
    with the observed lookahead; `noisy` the same with the people's positions seen with
    noise of 0.05 m and velocities from their differences, `noisy-tracked` those positions
    through the PeopleTracker (`truth`: given the simulator's people). `crowds` (each a list
    of `key=value` changes to the model's world) drive a model file through a Navigator
    that may predict with those crowd models too (`Navigator`'s `crowds`), one robot at a
    time.
    `search` = (depth, beam) makes a value policy search deeper (`ValuePolicy.search`);
    `lookahead_model` `observed` (or `standing`) makes it look ahead with only what a robot
    observes (`elevnav.policies.crowd_model`), in the world its model file records (a policy
    without one: `cfg`), while the simulator runs `cfg`.

    With `workers` (Ray on this machine with that many cores) or `address` (a Ray cluster)
    the cases are split into batches run by Ray tasks; `policy` must then be a baseline's
    name or a model file's path (loaded by every task, with `shield`). The numbers are the
    same, bit for bit, as a local run: every case depends only on its seed."""
    if scenarios is None and not (
        humans
        and all(
            isinstance(n, int | np.integer) and not isinstance(n, bool) and n >= 0 for n in humans
        )
    ):
        raise ValueError(f"humans must be one or more crowd sizes (ints >= 0), got {humans!r}")
    n_max = max([len(s.humans) for s in scenarios] + [1]) if scenarios is not None else max(humans)
    total = len(scenarios) if scenarios is not None else episodes * len(humans)
    if total == 0:
        raise ValueError("nothing to evaluate: no test cases (an empty scenario list?)")
    done = [0]

    def tick(count: int = 1) -> None:
        before, done[0] = done[0], done[0] + count
        if progress and (done[0] // 50 > before // 50 or done[0] == total):
            sys.stderr.write(f"\revaluate {done[0]}/{total}")
            if done[0] == total:
                sys.stderr.write("\n")
            sys.stderr.flush()

    option = (
        (search is not None and "a deeper search (--lookahead/--beam)")
        or (lookahead_model not in (None, "exact") and "--lookahead-model")
        or (shield_margin not in (None, 0.0) and "--shield-margin")
        or (shield_hold and "--shield-hold")
    )
    decide = Rule(search, lookahead_model, shield_margin, tuple(model_set), shield_hold)
    if split not in SPLITS:
        raise ValueError(f"split must be one of {list(SPLITS)}, got {split!r}")
    if sense not in SENSES:
        raise ValueError(f"sense must be one of {list(SENSES)}, got {sense!r}")
    if sense != "truth" or crowds:
        via = f"--sense {sense}" if sense != "truth" else "--candidate-crowd"
        if workers is not None or address is not None:
            raise ValueError(f"{via} runs one robot at a time here: drop --workers/--address")
        if model_set:
            raise ValueError(
                f"--model-set is not for {via} (its Navigator predicts the model file's world)"
            )
        if not isinstance(policy, str) or policy in BASELINES:
            raise ValueError(
                f"{via} drives a model file (.zip or .onnx) through a "
                "Navigator, not a baseline or a policy object"
            )
        from elevnav.robot.sim import sensed_policy

        policy = sensed_policy(
            policy,
            cfg,
            shield,
            search,
            shield_margin,
            None if lookahead_model == "exact" else lookahead_model,
            sense,
            crowds,
            shield_hold,
        )
        num_envs, decide, option = 1, Rule(), False  # the Navigator took the rule
    if option and (
        policy in BASELINES if isinstance(policy, str) else not isinstance(policy, ValuePolicy)
    ):
        name = policy if isinstance(policy, str) else policy.name
        raise ValueError(f"{option} is for value models, not {name}")
    if workers is None and address is None:
        if isinstance(policy, str):
            policy, _, _ = load_policy_or_baseline(policy, None, shield)
        apply_rule(policy, decide, cfg)
        jobs = make_jobs(humans, episodes, scenarios, max(total, 1))
        runs = [
            run_job(policy, cfg, job, seed, num_envs, n_max, scenarios, lambda _ep: tick(), split)
            for job in jobs
        ]
    else:
        if not isinstance(policy, str):
            raise ValueError("distributed evaluation needs the policy's name or model path")
        from elevnav.evaluation.distributed import run_on_ray

        runs, jobs = run_on_ray(
            policy,
            cfg,
            humans,
            episodes,
            seed,
            num_envs,
            n_max,
            scenarios,
            workers,
            address,
            shield,
            decide,
            tick,
            split,
        )
    by_row: dict[int, list[Episode]] = {}
    for job, eps in zip(jobs, runs):
        by_row.setdefault(job.humans, []).extend(eps)
    # A scenario file's row is named by its largest crowd.
    crowd = max([len(s.humans) for s in scenarios or []], default=-1)
    return [summarize(crowd if n == -1 else n, eps, cfg) for n, eps in by_row.items()]
