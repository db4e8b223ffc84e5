"""An evaluation's results as the paper's Tables I and II (Markdown), JSON and CSV."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
from dataclasses import asdict
from pathlib import Path

from elevnav.config import to_dict
from elevnav.evaluation.metrics import CrowdResult, metric_ci95
from elevnav.io import json_text, write_text_atomic
from elevnav.policies import BASELINES
from elevnav.stats import UNBOUNDED, ci_text, mean_ci95
from elevnav.world.config import WorldConfig

__all__ = [
    "tables_markdown",
    "results_json",
    "model_sha256",
    "results_csv",
    "write_outputs",
    "results_by_size",
    "seeds_cell",
    "paired_cell",
]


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


def results_by_size(path: str | Path) -> dict[int, dict]:
    """A result file's (`evaluate --json`) rows by crowd size."""
    return {r["humans"]: r for r in json.loads(Path(path).read_text())["results"]}


def seeds_cell(runs: list[dict[int, dict]], humans: int) -> str:
    """Success at one crowd size over runs (one per training seed: the mean and its 95 %
    interval; one run: its figure), then their mean collision rate."""
    mean, ci = metric_ci95("success", [run[humans]["success"] for run in runs])
    collision = sum(run[humans]["collision"] for run in runs) / len(runs)
    return f"{ci_text(mean, ci, 3, len(runs))} / {collision:.3f}"


def paired_cell(runs: list[dict[int, dict]], base: list[dict[int, dict]], humans: int) -> str:
    """Success of `runs` minus `base` at one crowd size, paired run by run (by training
    seed): the mean and its 95 % interval."""
    diffs = [r[humans]["success"] - b[humans]["success"] for r, b in zip(runs, base, strict=True)]
    mean, ci = mean_ci95(diffs, UNBOUNDED)
    lo, mid, hi = (round(x, 3) + 0.0 for x in (ci[0], mean, ci[1]))  # + 0.0: no "-0.000"
    return f"{mid:+.3f} [{lo:+.3f}, {hi:+.3f}]"
