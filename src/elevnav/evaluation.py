"""Evaluation: the paper's metrics per crowd size, as Tables I and II, JSON and CSV.

Test cases come from the `test` seed range (disjoint from imitation, training and validation
cases); each crowd size n has its own cases: episode i with n humans is seeded by
(seed, test, n * 1_000_000 + i).
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from elevnav.config import override, to_dict
from elevnav.io import json_text, write_text_atomic
from elevnav.policies import BASELINES, ValuePolicy, load_policy_or_baseline
from elevnav.policies.base import Policy
from elevnav.rollout import Episode, episode_scenario, run_episodes
from elevnav.stats import metric_ci95
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import COLLISION_CAUSES, World
from elevnav.world.scenarios import Scenario

__all__ = [
    "CrowdResult",
    "evaluate",
    "run_test_cases",
    "case_indices",
    "case_scenarios",
    "run_validation_cases",
    "tables_markdown",
    "model_sha256",
    "results_json",
    "decision_rule",
    "results_csv",
    "summarize",
    "over_seeds",
    "SEED_METRICS",
]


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


def summarize(humans: int, episodes: list[Episode], cfg: WorldConfig) -> CrowdResult:
    """The paper's metrics (and ours) over finished episodes."""
    events = [e.event for e in episodes]
    n = len(episodes)
    if n == 0:
        raise ValueError("no episodes to summarize (zero test cases or an empty scenario list)")
    times = [e.steps * cfg.time_step for e in episodes if e.event == "success"]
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


class _Job(NamedTuple):
    """A slice of an evaluation: test cases first..first+cases-1 with `humans` humans, or
    (humans = -1) the scenarios first..first+cases-1."""

    humans: int
    first: int
    cases: int


def _run_job(
    policy: Policy,
    cfg: WorldConfig,
    job: _Job,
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


def _jobs(
    humans: list[int], episodes: int, scenarios: list[Scenario] | None, size: int
) -> list[_Job]:
    rows = [(-1, len(scenarios))] if scenarios is not None else [(n, episodes) for n in humans]
    return [
        _Job(n, first, min(size, total - first))
        for n, total in rows
        for first in range(0, total, size)
    ]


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
) -> list[CrowdResult]:
    """Metrics of `policy` per crowd size in `humans` (or over `scenarios`, one row), on the
    cases of `split`: `test` (development: every choice is made on these) or `final` (a case
    stream no experiment reads; `benchmarks/final.py` scores each shipped model on it once).
    `sense="lidar"` drives a model file through a Navigator that sees the people by the
    simulated lidar, detector and tracker (`elevnav.robot.senses`), one robot at a time,
    with the observed lookahead; `noisy` the same with the people's positions seen with
    noise of 0.05 m and velocities from their differences, `noisy-tracked` those positions
    through the PeopleTracker (`truth`: given the simulator's people).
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
    )
    decide = Rule(search, lookahead_model, shield_margin, tuple(model_set))
    if split not in SPLITS:
        raise ValueError(f"split must be one of {list(SPLITS)}, got {split!r}")
    if sense not in SENSES:
        raise ValueError(f"sense must be one of {list(SENSES)}, got {sense!r}")
    if sense != "truth":
        if workers is not None or address is not None:
            raise ValueError(
                f"--sense {sense} runs one robot at a time here: drop --workers/--address"
            )
        if model_set:
            raise ValueError(
                f"--model-set is not for --sense {sense} (its Navigator predicts "
                "the model file's world)"
            )
        if not isinstance(policy, str) or policy in BASELINES:
            raise ValueError(
                f"--sense {sense} drives a model file (.zip or .onnx) through a "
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
        _rule(policy, decide, cfg)
        jobs = _jobs(humans, episodes, scenarios, max(total, 1))
        runs = [
            _run_job(policy, cfg, job, seed, num_envs, n_max, scenarios, lambda _ep: tick(), split)
            for job in jobs
        ]
    else:
        if not isinstance(policy, str):
            raise ValueError("distributed evaluation needs the policy's name or model path")
        runs, jobs = _run_on_ray(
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


def _run_on_ray(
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
) -> tuple[list[list[Episode]], list[_Job]]:
    """The jobs of an evaluation as Ray tasks (a few per core), their episodes in order."""
    from elevnav.cluster import connect, require_ray

    ray = require_ray()
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    model = None if name in BASELINES else Path(name).read_bytes()
    with connect(address, workers):
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        total = len(scenarios) if scenarios is not None else episodes * len(humans)
        jobs = _jobs(humans, episodes, scenarios, max(num_envs, -(-total // (4 * cpus))))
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


def _remote_job(shared: tuple, job: _Job) -> list[Episode]:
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
    _rule(policy, rule, cfg)
    return _run_job(policy, cfg, job, seed, num_envs, n_max, scenarios, split=split)


SPLITS = ("test", "final")
"""The case streams: `test` (development) and `final` (untouched: scored once per shipped
model by benchmarks/final.py)."""
SENSES = ("truth", "lidar", "noisy", "noisy-tracked")
"""How an evaluated policy knows the people: the simulator's, its lidar's, or the
simulator's with noise (`--sense`; elevnav.robot.senses)."""


class Rule(NamedTuple):
    """How a value model decides in an evaluation where it is told otherwise than its file's
    own rule (None: the file's): a deeper search (depth, beam), what its lookahead knows of
    the crowd, the shield's margin, and changes (`key=value`) to the world an observed
    lookahead predicts."""

    search: tuple[int, int | None] | None = None
    lookahead_model: str | None = None
    shield_margin: float | None = None
    model_set: tuple[str, ...] = ()


def _rule(policy: Policy, rule: Rule, cfg: WorldConfig) -> None:
    """Make a value policy decide by `rule`; an observed lookahead predicts its model file's
    world (or `cfg`, the test world, for a policy without one) with `rule.model_set`."""
    if not isinstance(policy, ValuePolicy):
        return
    if rule.search is not None:
        policy.search(*rule.search)
    model = rule.lookahead_model or policy.crowd_model
    if rule.model_set and model == "exact":
        raise ValueError(
            "--model-set changes the world an observed lookahead predicts: give "
            "--lookahead-model observed (the exact one steps the simulator's)"
        )
    if rule.lookahead_model is not None or rule.model_set:
        own = override(policy.trained_world or cfg, list(rule.model_set))
        policy.predict(model, World(own) if model != "exact" else None)
    if rule.shield_margin is not None:
        policy.shield_margin = rule.shield_margin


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
    return run_episodes(
        World(cfg),
        policy,
        case_indices(humans, episodes, first),
        seed,
        split,
        (humans, humans),
        n_max or max(humans, 1),
        num_envs,
        record=record,
        on_episode=on_episode,
    )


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
    return run_episodes(
        World(cfg),
        policy,
        range(first, episodes, every),
        seed,
        "validation",
        (humans, humans),
        n_max or max(humans, 1),
        num_envs,
    )


def _cell(value: float, digits: int) -> str:
    """A table's number, or `-` where there is none (the time of no success)."""
    return f"{value:.{digits}f}" if math.isfinite(value) else "-"


def tables_markdown(rows: dict[str, list[CrowdResult]]) -> str:
    """Tables I (success, timeout, time) and II (collision, reward) for several policies."""
    sizes = [r.humans for r in next(iter(rows.values()))]
    label = [("scenarios" if n < 0 else f"{n} humans") for n in sizes]
    head1 = "| Method | " + " | ".join(f"{s} success | timeout | time (s)" for s in label) + " |"
    head2 = "| Method | " + " | ".join(f"{s} collision | reward" for s in label) + " |"
    t1 = [head1, "|---|" + "---:|---:|---:|" * len(sizes)]
    t2 = [head2, "|---|" + "---:|---:|" * len(sizes)]
    for name, results in rows.items():
        t1.append(
            f"| {name} | "
            + " | ".join(f"{r.success:.2f} | {r.timeout:.2f} | {_cell(r.time, 2)}" for r in results)
            + " |"
        )
        t2.append(
            f"| {name} | "
            + " | ".join(f"{r.collision:.2f} | {r.reward:.4f}" for r in results)
            + " |"
        )
    return (
        "Table I: efficiency\n\n"
        + "\n".join(t1)
        + "\n\nTable II: safety and total reward\n\n"
        + "\n".join(t2)
        + "\n"
    )


def results_json(
    name: str,
    seed: int,
    results: list[CrowdResult],
    cfg: WorldConfig,
    model: str | None = None,
    decision: dict | None = None,
    split: str = "test",
) -> str:
    """The `evaluate --json` document (SPEC.md section 5), with the whole test world `cfg`,
    for a model file `model` its SHA-256 and the `decision` rule it acted by (`decision_rule`):
    a result never stands for another model, world or rule than the one it was measured with."""
    doc = {"policy": name, "seed": seed, "split": split}
    doc |= {"results": [asdict(r) for r in results]}
    doc |= {"world": to_dict(cfg)}
    if model is not None and (sha := model_sha256(model)):
        doc |= {"model_sha256": sha}
    if decision is not None:
        doc |= {"decision": decision}
    return json_text(doc)


def decision_rule(
    policy: Policy,
    shield: bool,
    search: tuple[int, int | None] | None = None,
    lookahead_model: str | None = None,
    shield_margin: float | None = None,
    model_set: list[str] | None = None,
    sense: str = "truth",
) -> dict:
    """How `policy` decides in an evaluation run with `shield` and `search`: for a value
    model also its search depth (`lookahead`, 1: the paper's), `beam`, beep gate and what its
    lookahead knows of the crowd (`lookahead_model`: `exact`, the simulator's hidden state;
    `observed`, what a robot sees)."""
    out: dict = {"shield": shield}
    if isinstance(policy, ValuePolicy):
        depth, beam = search or (policy.depth, policy.beam)
        out |= {"lookahead": depth, "beam": beam, "beep_gate": policy.beep_gate}
        out |= {"lookahead_model": lookahead_model or policy.crowd_model}
        margin = policy.shield_margin if shield_margin is None else shield_margin
        out |= {"shield_margin": margin}
        if model_set:
            out |= {"model_set": list(model_set)}
    if sense != "truth":
        out |= {
            "sense": sense,
            "lookahead_model": "observed"
            if lookahead_model in (None, "exact")
            else lookahead_model,
        }
    return out


def model_sha256(model: str | Path) -> str:
    """A model file's SHA-256 ("" for a baseline's name): what identifies a model's results
    wherever its file lies."""
    path = Path(model)
    return "" if str(model) in BASELINES else hashlib.sha256(path.read_bytes()).hexdigest()


def results_csv(name: str, seed: int, results: list[CrowdResult]) -> str:
    """One CSV row per crowd size."""
    buf = io.StringIO()
    fields = ["policy", "seed", *asdict(results[0]).keys()]
    writer = csv.DictWriter(buf, fieldnames=fields)
    writer.writeheader()
    for r in results:
        writer.writerow({"policy": name, "seed": seed, **asdict(r)})
    return buf.getvalue()


def write_outputs(
    name: str,
    seed: int,
    results: list[CrowdResult],
    cfg: WorldConfig,
    json_out: str | None,
    csv_out: str | None,
    model: str | None = None,
    decision: dict | None = None,
    split: str = "test",
) -> list[str]:
    """Write the requested JSON/CSV files atomically; returns what was written."""
    written = []
    if json_out:
        doc = results_json(name, seed, results, cfg, model, decision, split)
        write_text_atomic(Path(json_out), doc)
        written.append(json_out)
    if csv_out:
        write_text_atomic(Path(csv_out), results_csv(name, seed, results))
        written.append(csv_out)
    return written
