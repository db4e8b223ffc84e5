"""An evaluation's cases as Ray tasks on this machine or a cluster (the one place that runs
Ray for evaluation): the numbers are the same, bit for bit, as a local run."""

from __future__ import annotations

from pathlib import Path

from elevnav.evaluation.cases import Job, make_jobs, run_job
from elevnav.evaluation.rule import Rule, apply_rule
from elevnav.policies import BASELINES, load_policy_or_baseline
from elevnav.rollout import Episode
from elevnav.world.config import WorldConfig
from elevnav.world.scenarios import Scenario

__all__ = ["run_on_ray"]


def run_on_ray(
    name: str,
    cfg: WorldConfig,
    humans: list[int],
    episodes: int,
    seed: int,
    num_envs: int,
    n_max: int,
    scenarios: list[Scenario] | None,
    workers: int | None,
    address: str | None,
    shield: bool,
    rule: Rule,
    tick,
    split: str = "test",
) -> tuple[list[list[Episode]], list[Job]]:
    """The jobs of an evaluation as Ray tasks (a few per core), their episodes in order."""
    from elevnav.cluster import connect, require_ray

    ray = require_ray()
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    model = None if name in BASELINES else Path(name).read_bytes()
    with connect(address, workers):
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        total = len(scenarios) if scenarios is not None else episodes * len(humans)
        jobs = make_jobs(humans, episodes, scenarios, max(num_envs, -(-total // (4 * cpus))))
        task = ray.remote(num_cpus=1)(_remote_job)
        shared = ray.put((name, model, shield, rule, cfg, seed, num_envs, n_max, scenarios, split))
        pending = {task.remote(shared, job): k for k, job in enumerate(jobs)}
        runs: list[list[Episode]] = [[] for _ in jobs]
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            k = pending.pop(ready[0])
            runs[k] = ray.get(ready[0])
            tick(len(runs[k]))
    return runs, jobs


def _remote_job(shared: tuple, job: Job) -> list[Episode]:
    """One job in a Ray worker: the policy rebuilt from its name or model file's bytes."""
    import tempfile

    from elevnav.process import keep_freed_memory

    keep_freed_memory()
    name, model, shield, rule, cfg, seed, num_envs, n_max, scenarios, split = shared
    if model is None:
        policy, _, _ = load_policy_or_baseline(name, cfg)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / Path(name).name
            path.write_bytes(model)
            policy, _, _ = load_policy_or_baseline(str(path), None, shield)
    apply_rule(policy, rule, cfg)
    return run_job(policy, cfg, job, seed, num_envs, n_max, scenarios, split=split)
