"""Training for the crowd by the door too (issue: learning you can trust, step 5; E3).

Every model is evaluated on the same 1000 test cases per crowd size (5-8 humans, test seed 0)
twice: with the paper's uniform placement and with the crowd by the door (`placement=door`:
half the crowd within `door_zone` of the door). A group of training seeds (a sweep folder's
trials, each trial's best.zip) is reported as the mean over the seeds with its 95 % interval
(Student's t); a single model file or a baseline as its one deterministic run.
Each model's results are written to docs/placement/GROUP-K-PLACEMENT.json as it finishes (a
rerun evaluates only what is missing), then the groups to docs/placement/summary.json and
summary.md.

Run: python experiments/placement.py [--episodes 1000] [--workers 2] [--only GROUP]
The groups come from (docs/experiments.md, E3):
  elevnav sweep paper-navformer-beep --seeds 0,1,2 --set world.placement=mixed \
      --set sgd=fused-fp32 --set sgd_steps_per_episode=10 --out sweeps/e3-mixed
  elevnav sweep paper-navformer-beep --seeds 1,2 \
      --set sgd=fused-fp32 --set sgd_steps_per_episode=10 --out sweeps/e3-uniform
and the then shipped navformer-beep model (now docs/experiments/e8/paper/navformer-beep-seed0.zip)
as the uniform group's seed 0 (the same recipe, trained with sgd = "autograd" before the fused
step existed). E3 ran in the paper's crowd, before people stepped aside by default: its
evaluations name that world (`CREEP`), so they do not change with the default.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from elevnav.evaluation import (
    SEED_METRICS,
    CrowdResult,
    evaluate,
    model_sha256,
    over_seeds,
    results_json,
)
from elevnav.io import write_text_atomic
from elevnav.stats import ci_text
from elevnav.world.config import WorldConfig, preset, saved_world

ROOT = Path(__file__).resolve().parents[1]
PLACEMENTS = ("uniform", "door")
CREEP = {"yield_time_horizon_obst": None}
"""The paper's crowd (beeped humans keep ORCA's 5 s wall horizon), in which E3 ran."""
SIZES = [5, 6, 7, 8]


def finished(sweep: Path) -> list[str]:
    """The best.zip of each finished trial of a sweep folder (it has its summary.json)."""
    runs = sorted((sweep / "trials").glob("*"))
    for run in runs:
        if not (run / "summary.json").is_file():
            print(f"{run.name} has not finished: left out", flush=True)
    return [str(run / "best.zip") for run in runs if (run / "summary.json").is_file()]


def groups(sweeps: Path) -> dict[str, tuple[str, list[str]]]:
    """Key -> (label, the model files or the baseline it stands for)."""
    return {
        "mixed": (
            "navformer-beep, trained on mixed placement (E3, seeds 0-2)",
            finished(sweeps / "e3-mixed"),
        ),
        "uniform": (
            "navformer-beep, trained on uniform placement (seeds 0-2)",
            [
                str(ROOT / "docs" / "experiments" / "e8" / "paper" / "navformer-beep-seed0.zip"),
                *finished(sweeps / "e3-uniform"),
            ],
        ),
        "orca-beep": ("orca-beep", ["orca-beep"]),
    }


def recorded(path: Path) -> list[CrowdResult]:
    """The per-size results an evaluation wrote to a JSON file."""
    return [CrowdResult(**r) for r in json.loads(path.read_text())["results"]]


def seed_cells(row: dict) -> str:
    """Success, collision, time and beeps of an `over_seeds` row: mean [95 %], as table cells."""
    metrics = (("success", 3), ("collision", 3), ("time", 2), ("beeps", 2))
    return " | ".join(ci_text(row[m], row[f"{m}_ci95"], d, row["seeds"]) for m, d in metrics)


def test_world(placement: str, world: dict[str, Any] | None = None) -> WorldConfig:
    """The paper preset's world on `placement`, with the `world` overrides."""
    return preset("paper", placement=placement, **(world or {}))


def cached(path: Path, model: str, episodes: int, cfg: WorldConfig) -> list[CrowdResult] | None:
    """The results `results` wrote to `path`, if they are for this model (its file's SHA-256,
    wherever the file now lies; a baseline by its name), number of cases and whole test
    world `cfg` (read as a model file's is: a field it predates has the value that meant
    then); else None."""
    if not path.is_file():
        return None
    doc = json.loads(path.read_text())
    sha = model_sha256(model)
    same = doc.get("model_sha256") == sha if sha else doc["policy"] == model
    world = doc.get("world")
    fits = doc["results"][0]["episodes"] == episodes and (
        world is not None and saved_world(world, str(path)) == cfg
    )
    return recorded(path) if same and fits else None


def results(
    out: Path,
    key: str,
    k: int,
    model: str,
    placement: str,
    episodes: int,
    workers: int | None,
    world: dict[str, Any] | None = None,
) -> list[CrowdResult]:
    """One model's results on one placement of the paper's world (with the `world` overrides,
    if any): OUT/KEY-K-PLACEMENT.json when it is `cached` there (so a rerun evaluates only
    what is missing), else evaluated now and written there with its whole test world."""
    path = out / f"{key}-{k}-{placement}.json"
    cfg = test_world(placement, world)
    if (got := cached(path, model, episodes, cfg)) is not None:
        return got
    got = evaluate(model, cfg, SIZES, episodes, 0, progress=False, workers=workers)
    write_text_atomic(path, results_json(model, 0, got, cfg, model))
    print(f"{key} {k} ({model}), {placement} placement: evaluated", flush=True)
    return got


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--sweeps", default=str(ROOT / "sweeps"))
    parser.add_argument("--workers", type=int, help="Ray workers on this machine")
    parser.add_argument("--only", help="evaluate only this group (mixed, uniform, orca-beep)")
    parser.add_argument("--out", default=str(ROOT / "docs" / "placement"))
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    for key, (label, models) in groups(Path(args.sweeps)).items():
        if args.only and key != args.only:
            continue
        if not models:
            raise SystemExit(f"{label}: no trials under {args.sweeps} (see --sweeps)")
        for placement in PLACEMENTS:
            per_seed = [
                results(out, key, k, m, placement, args.episodes, args.workers, CREEP)
                for k, m in enumerate(models)
            ]
            for row in over_seeds(per_seed):
                rows.append({"policy": label, "placement": placement, **row, "models": models})
    if args.only:
        return
    doc = {"episodes": args.episodes, "test_seed": 0, "metrics": SEED_METRICS, "rows": rows}
    write_text_atomic(out / "summary.json", json.dumps(doc, indent=2) + "\n")
    lines = [
        f"{args.episodes} test cases per crowd size and placement (test seed 0), shielded. "
        "Groups of seeds: mean [95 % interval over the training seeds].",
        "",
        "| policy | test placement | humans | success | collision | time (s) | beeps |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r['policy']} | {r['placement']} | {r['humans']} | {seed_cells(r)} |")
    text = "\n".join(lines) + "\n"
    write_text_atomic(out / "summary.md", text)
    print(text)


if __name__ == "__main__":
    main()
