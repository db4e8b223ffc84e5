"""Sweeps: a grid of seeds x settings, each trial an ordinary run folder, run by Ray Tune.

`elevnav sweep CONFIG --seeds 0,1,2 --set key=v1,v2 --out DIR` builds the grid, runs the
trials that are not finished (one per core by default; on a cluster with `--address`), and
writes what they gave:

- `DIR/trials/NAME/`: a run folder as `elevnav train` makes it (config.json, TensorBoard,
  checkpoints, best.zip, summary.json). A rerun skips a trial whose summary.json exists and
  resumes one with a checkpoint; Tune retries a trial whose worker died, and the retry
  resumes from the trial's last checkpoint, so it ends with the model of an unbroken run.
- `DIR/sweep.json`: the config, every trial (seed, overrides, run folder, status, best
  validation, minutes) and per setting the mean and 95 % interval (Student's t) over seeds.
- `DIR/sweep.md`: the groups as a Markdown table; `DIR/sweep.png`: validation success
  against episodes and against minutes, the mean and the band of each group over its seeds.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from elevnav.config import ConfigError, from_dict, parse_value, to_dict
from elevnav.evaluation.metrics import metric_ci95
from elevnav.io import json_text, write_text_atomic
from elevnav.process import keep_freed_memory
from elevnav.train.config import TrainConfig, load_train_config

__all__ = [
    "Trial",
    "parse_grid",
    "make_trials",
    "trial_name",
    "parse_trial_name",
    "run_trial",
    "run_sweep",
    "aggregate",
    "sweep_markdown",
    "plot_sweep",
]

METRICS = ("success", "collision", "timeout", "reward", "time", "beeps")
"""Validation metrics a sweep aggregates over seeds (those a trial's best validation has)."""


@dataclass
class Trial:
    """One run of the grid: its seed, its overrides and its run folder."""

    seed: int
    overrides: dict[str, Any]
    run: Path
    config: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def status(self) -> str:
        """`done` when the run folder has its summary, else `pending`."""
        return "done" if (self.run / "summary.json").is_file() else "pending"

    def summary(self) -> dict[str, Any] | None:
        """The run's summary.json, when it has finished."""
        path = self.run / "summary.json"
        return json.loads(path.read_text()) if path.is_file() else None


def _split_values(text: str) -> list[str]:
    """`v1,v2,...` split at the commas outside brackets and quotes (`[0,1],[2,3]` is two)."""
    parts, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return parts


def parse_grid(assignments: list[str]) -> tuple[list[str], list[dict[str, Any]]]:
    """`key=v1,v2` strings as (the `key=value` overrides every trial shares: those with one
    value, the settings: every combination of the others, each a dict of overrides; one
    empty dict when there are none)."""
    fixed: list[str] = []
    axes: list[list[tuple[str, Any]]] = []
    for item in assignments:
        key, sep, text = item.partition("=")
        if not sep or not key or not text:
            raise ConfigError(f"--set {item!r} must look like key=value or key=v1,v2,...")
        if key == "seed":
            raise ConfigError("give seeds with --seeds, not --set seed=...")
        values = _split_values(text)
        if len(values) == 1:
            fixed.append(item)
        else:
            axes.append([(key, parse_value(v)) for v in values])
    return fixed, [dict(combo) for combo in itertools.product(*axes)]


def _slug(overrides: dict[str, Any]) -> str:
    text = "__".join(f"{k}={json.dumps(v)}" for k, v in overrides.items())
    return re.sub(r"[^A-Za-z0-9_.=,+-]", "", text.replace(" ", ""))


def trial_name(name: str, seed: int, overrides: dict[str, Any]) -> str:
    """A trial's folder name: `{name}__seed{S}` and its grid setting, `__key=value...`."""
    return f"{name}__seed{seed}" + (f"__{_slug(overrides)}" if overrides else "")


_TRIAL = re.compile(r"^(?P<name>.+?)__seed(?P<seed>\d+)(?:__(?P<setting>.+))?$")


def parse_trial_name(folder: str) -> tuple[str, int, str]:
    """(config name, seed, setting: the part after the seed, "" if none) of a trial's folder
    name; ValueError if it is not one."""
    m = _TRIAL.match(folder)
    if m is None:
        raise ValueError(f"{folder} is not a sweep trial's folder name")
    return m["name"], int(m["seed"]), m["setting"] or ""


def make_trials(
    config: str, seeds: list[int], sets: list[str], out: Path, cpus_per_trial: int = 1
) -> tuple[TrainConfig, list[Trial]]:
    """The base config (with the overrides every trial shares) and the trials of the grid
    of `sets` (`parse_grid`) x seeds, every config checked here, before anything runs. A
    trial's `threads` is `cpus_per_trial` unless `sets` names it."""
    if not seeds:
        raise ConfigError("--seeds must name at least one seed")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds repeats a seed: {seeds}")
    fixed, settings = parse_grid(sets)
    shared = [f"threads={cpus_per_trial}", *fixed]
    base = load_train_config(config, shared)
    trials, names = [], set()
    for overrides in settings:
        for seed in seeds:
            cfg = load_train_config(
                config,
                [*shared, f"seed={seed}", *(f"{k}={json.dumps(v)}" for k, v in overrides.items())],
            )
            name = trial_name(cfg.name, seed, overrides)
            if name in names:
                raise ConfigError(f"two trials would share the folder {name}")
            names.add(name)
            trials.append(Trial(seed, overrides, out / "trials" / name, to_dict(cfg)))
    return base, trials


def run_trial(config: dict[str, Any], run: str | Path) -> dict[str, Any]:
    """Train one trial into its run folder (resuming it from its checkpoint if it has one;
    nothing if it has finished); its summary."""
    from elevnav.train.trainer import train

    run = Path(run)
    if not (run / "summary.json").is_file():
        cfg = from_dict(TrainConfig, config, where="trial config")
        if (run / "checkpoint.pt").is_file():
            train(cfg, resume=run, progress=False)
        else:  # new, or stopped during imitation (which keeps no checkpoint): start afresh
            if run.exists():
                shutil.rmtree(run)
            train(cfg, run_dir=run, progress=False)
    return json.loads((run / "summary.json").read_text())


def _tune_trial(params: dict[str, Any], trials: list[dict[str, Any]]) -> None:
    from ray import tune

    keep_freed_memory()  # this worker process is ours, as the CLI's is
    spec = trials[params["index"]]
    try:
        summary = run_trial(spec["config"], spec["run"])
    except Exception as err:  # the trial's own error (not a dead worker): retrying repeats it
        tune.report({"error": f"{type(err).__name__}: {err}"})
        return
    best = summary.get("best") or {}
    tune.report(
        {k: v for k, v in best.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
        | {"minutes": summary["minutes"]}
    )


def _trial_entry(trial: Trial, status: str) -> dict[str, Any]:
    summary = trial.summary()
    best = (summary or {}).get("best") or {}
    return {
        "seed": trial.seed,
        "overrides": trial.overrides,
        "run": str(trial.run),
        "status": "done" if summary else status,
        "best_validation": {k: best[k] for k in METRICS if k in best} or None,
        "minutes": summary["minutes"] if summary else None,
    }


def aggregate(trials: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per setting (the trials' overrides), over its finished trials: n and, for each
    validation metric, the mean and 95 % interval (`success_mean`, `success_ci95`, ...;
    a rate's interval is clipped to [0, 1])."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for t in trials:
        groups.setdefault(json.dumps(t["overrides"], sort_keys=True), []).append(t)
    out = []
    for members in groups.values():
        done = [t for t in members if t["status"] == "done" and t["best_validation"]]
        row: dict[str, Any] = {
            "overrides": members[0]["overrides"],
            "n": len(done),
            "seeds": [t["seed"] for t in done],
        }
        for key in (*METRICS, "minutes"):
            vals = [
                t["best_validation"].get(key) if key != "minutes" else t["minutes"] for t in done
            ]
            vals = [v for v in vals if v is not None]
            if vals:
                mean, ci = metric_ci95(key, vals)
                row[f"{key}_mean"], row[f"{key}_ci95"] = mean, ci
            else:
                row[f"{key}_mean"], row[f"{key}_ci95"] = None, None
        out.append(row)
    return out


def sweep_markdown(doc: dict[str, Any]) -> str:
    """The groups of a sweep.json as a Markdown table (mean [95 % interval] over seeds)."""

    def cell(row: dict[str, Any], key: str, digits: int = 3) -> str:
        mean, ci = row.get(f"{key}_mean"), row.get(f"{key}_ci95")
        if mean is None or ci is None:
            return "-"
        return f"{mean:.{digits}f} [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"

    lines = [
        f"Sweep of `{doc['config']['name']}`: best validation of each trial, mean "
        f"[95 % interval] over seeds",
        "",
        "| setting | n | success | collision | timeout | reward | beeps | minutes |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in doc["groups"]:
        setting = ", ".join(f"{k}={json.dumps(v)}" for k, v in row["overrides"].items())
        lines.append(
            f"| {setting or '(base)'} | {row['n']} | "
            + " | ".join(
                cell(row, k, 1 if k == "minutes" else 3)
                for k in ("success", "collision", "timeout", "reward", "beeps", "minutes")
            )
            + " |"
        )
    return "\n".join(lines) + "\n"


def plot_sweep(doc: dict[str, Any], path: Path) -> Path:
    """Validation success against RL episodes and against minutes: each group's mean over
    its seeds, and the band from its lowest to its highest seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for row in doc["groups"]:
        label = ", ".join(f"{k}={v}" for k, v in row["overrides"].items()) or "base"
        histories = [
            json.loads((Path(t["run"]) / "summary.json").read_text())["validation"]
            for t in doc["trials"]
            if t["status"] == "done" and t["overrides"] == row["overrides"]
        ]
        histories = [h for h in histories if h]
        if not histories:
            continue
        k = min(len(h) for h in histories)
        success = np.array([[v["success"] for v in h[:k]] for h in histories])
        episodes = [v["episode"] for v in histories[0][:k]]
        minutes = np.array([[v["minutes"] for v in h[:k]] for h in histories]).mean(axis=0)
        for ax, x in ((axes[0], episodes), (axes[1], minutes)):
            (line,) = ax.plot(
                x, success.mean(axis=0), marker="o", label=f"{label} (n={len(histories)})"
            )
            ax.fill_between(
                x, success.min(axis=0), success.max(axis=0), alpha=0.2, color=line.get_color()
            )
    axes[0].set_xlabel("RL episodes")
    axes[1].set_xlabel("minutes (mean over seeds)")
    axes[0].set_ylabel("validation success")
    axes[0].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"sweep of {doc['config']['name']}: mean and seed range")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


class _Counter:
    """Trial statuses of the sweep, printed as they change."""

    def __init__(self, trials: list[Trial], out: Path, base: TrainConfig, quiet: bool):
        self.trials, self.out, self.base, self.quiet = trials, out, base, quiet
        self.status = {i: t.status for i, t in enumerate(trials)}
        self.t0 = time.time()

    def set(self, index: int, status: str, line: str | None = None) -> None:
        self.status[index] = status
        self.write()
        if not self.quiet:
            counts = {
                s: list(self.status.values()).count(s)
                for s in ("running", "done", "failed", "pending")
            }
            live = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
            sys.stderr.write(
                (f"{line}\n" if line else "") + f"[{time.time() - self.t0:6.0f}s] trials: {live}\n"
            )
            sys.stderr.flush()

    def document(self) -> dict[str, Any]:
        entries = [_trial_entry(t, self.status[i]) for i, t in enumerate(self.trials)]
        return {"config": to_dict(self.base), "trials": entries, "groups": aggregate(entries)}

    def write(self) -> dict[str, Any]:
        doc = self.document()
        write_text_atomic(self.out / "sweep.json", json_text(doc))
        return doc


def _callback(counter: _Counter):
    from ray import tune

    class Progress(tune.Callback):
        """Our one line per finished trial and the live count, in place of Tune's tables."""

        def on_trial_start(self, iteration, trials, trial, **info):
            counter.set(trial.config["index"], "running")

        def on_trial_recover(self, iteration, trials, trial, **info):
            name = counter.trials[trial.config["index"]].run.name
            counter.set(
                trial.config["index"],
                "running",
                f"trial {name}: its worker failed; retrying from its last checkpoint",
            )

        def on_trial_complete(self, iteration, trials, trial, **info):
            t = counter.trials[trial.config["index"]]
            error = (trial.last_result or {}).get("error")
            if error:
                counter.set(trial.config["index"], "failed", f"trial {t.run.name} failed: {error}")
                return
            best = (t.summary() or {}).get("best") or {}
            counter.set(
                trial.config["index"],
                "done",
                f"trial {t.run.name} done: best validation success "
                f"{best.get('success', float('nan')):.3f}",
            )

        def on_trial_error(self, iteration, trials, trial, **info):
            t = counter.trials[trial.config["index"]]
            counter.set(
                trial.config["index"],
                "failed",
                f"trial {t.run.name} failed (see {trial.path}/error.txt)",
            )

    return Progress()


def run_sweep(
    config: str,
    seeds: list[int],
    sets: list[str],
    out: str | Path,
    address: str | None = None,
    cpus_per_trial: int = 1,
    max_failures: int = 3,
    quiet: bool = False,
) -> dict[str, Any]:
    """Run the sweep's unfinished trials on Ray Tune and write sweep.json, sweep.md and
    sweep.png into `out`; returns the sweep.json document (with `ray_start_s`, the seconds
    Ray took to start, and `wall_s`)."""
    from elevnav.cluster import connect, require_ray

    if cpus_per_trial < 1:
        raise ConfigError(f"--cpus-per-trial must be >= 1, got {cpus_per_trial}")
    cores = os.cpu_count() or 1
    if address is None and cpus_per_trial > cores:  # no Ray to start to know that
        raise ConfigError(
            f"--cpus-per-trial {cpus_per_trial} is more than any machine of the cluster has "
            f"(this one, {cores} cores): no trial could ever start"
        )
    out = Path(out)
    base, trials = make_trials(config, seeds, sets, out, cpus_per_trial)
    ray = require_ray()
    # Tune's own console tables: our progress lines replace them.
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    from ray import tune

    counter = _Counter(trials, out, base, quiet)
    todo = [i for i, t in enumerate(trials) if t.status != "done"]
    t0 = time.perf_counter()
    start_s = 0.0
    if not quiet:
        sys.stderr.write(
            f"sweep of {base.name}: {len(trials)} trials, {len(trials) - len(todo)}"
            f" finished already, {len(todo)} to run\n"
        )
    counter.write()
    if todo:
        specs = [{"config": t.config, "run": str(t.run.resolve())} for t in trials]
        with connect(address) as start_s:
            cpus = max((n.get("Resources", {}).get("CPU", 0.0) for n in ray.nodes()), default=0)
            if cpus_per_trial > cpus:
                raise ConfigError(
                    f"--cpus-per-trial {cpus_per_trial} is more than any machine of the "
                    f"cluster has ({cpus:g} cores): no trial could ever start"
                )
            tuner = tune.Tuner(
                tune.with_resources(
                    tune.with_parameters(_tune_trial, trials=specs), {"cpu": cpus_per_trial}
                ),
                param_space={"index": tune.grid_search(todo)},
                # A worker process trains trial after trial: imports and compiled kernels
                # load once per worker, not once per trial.
                tune_config=tune.TuneConfig(reuse_actors=True),
                run_config=tune.RunConfig(
                    name=f"tune-{time.strftime('%Y%m%d-%H%M%S')}",
                    storage_path=str((out / "ray").resolve()),
                    failure_config=tune.FailureConfig(max_failures=max_failures),
                    callbacks=[_callback(counter)],
                    verbose=0,
                ),
            )
            tuner.fit()
    doc = counter.write()
    write_text_atomic(out / "sweep.md", sweep_markdown(doc))
    plot_sweep(doc, out / "sweep.png")
    failed = [t["run"] for t in doc["trials"] if t["status"] == "failed"]
    if failed and not quiet:
        sys.stderr.write(f"{len(failed)} trials failed: rerun the sweep to retry them\n")
    return {**doc, "ray_start_s": start_s, "wall_s": time.perf_counter() - t0}
