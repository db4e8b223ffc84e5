"""Every shipped variant over 3 training seeds (issue: learning you can trust, step 4; E5).

A variant's seeds are the shipped models/VARIANT.zip and models/seeds/VARIANT-seedK.zip (the
best.zip of seed K's run of the same recipe, its run's summary beside it); a file's seed is
the one its meta.json says it was trained with. Each is evaluated on the same 1000 test cases
per crowd size (5-8 humans, uniform placement, test seed 0, shielded) and on the training
runs' 500 validation cases (8 humans, validation seed 0: the cases every run now validates
on). The first table gives the mean over the seeds with its 95 % interval (Student's t), the
second each seed's validation success and which seed is shipped. Results are kept per model
in docs/seeds/, keyed by the model's SHA-256 (a rerun evaluates only what is missing); the
summary goes to docs/seeds/summary.json and summary.md.

`navformer-beep-need` (navformer-beep trained with a beep priced by need for 20000 RL
episodes, E19; models/README.md) is tested in its own world, with its price: every model is,
the test world taking whatever its own differs in from the default (`world_changes`).

The beep variants' seeds were trained in the default world (people who step aside):
sarl-beep's in E8, navformer-beep's in E10 (exploring with epsilon 0.1 throughout; E8's are
in docs/experiments/e8/, the paper-world ones in docs/experiments/e8/paper/, both read by
experiments/step_aside_training.py).

Run: python experiments/seeds.py [--episodes 1000] [--workers 2]
The seeds come from (docs/experiments.md, E5, E8 and E10):
  elevnav sweep VARIANT --seeds 1,2 --set sgd=fused-fp32 --set sgd_steps_per_episode=10
  (VARIANT: sarl, navformer; the beep variants: `elevnav train VARIANT --set seed=K --set
  threads=1 --set sgd=fused-fp32 --set sgd_steps_per_episode=10`, K = 0, 1, 2, E8, with
  `--set epsilon_switch=0` for navformer-beep, E10), each run's best.zip and summary.json
  copied to models/seeds/VARIANT-seedK.zip and .summary.json (the best seed's to
  models/VARIANT.zip and .summary.json).
"""

from __future__ import annotations

import argparse
import json
import zipfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

from placement import SIZES, results, seed_cells

from elevnav.config import to_dict
from elevnav.evaluation import (
    SEED_METRICS,
    model_sha256,
    over_seeds,
    run_validation_cases,
    summarize,
)
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline
from elevnav.world.config import preset

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("sarl", "sarl-beep", "navformer", "navformer-beep")
SHIPPED = (*VARIANTS, "navformer-beep-need")
"""Every shipped model's name: the paper's variants and navformer-beep trained with a beep
priced by need (models/README.md)."""
VAL_CASES, VAL_HUMANS = 500, 8


def _train_config(path: Path) -> dict:
    """The training config a model file's meta.json keeps."""
    with zipfile.ZipFile(path) as z:
        return json.loads(z.read("meta.json"))["train"]["config"]


def model_seed(path: Path) -> int:
    """The seed a model file's meta.json says it was trained with."""
    return int(_train_config(path)["seed"])


def model_variant(path: Path) -> str:
    """The variant (sarl, navformer-beep, ...) a model file's meta.json says it is."""
    return str(_train_config(path)["name"])


def seed_models(variant: str) -> dict[int, Path]:
    """Training seed -> model file: the shipped model and the kept seeds of its recipe."""
    files = [ROOT / "models" / f"{variant}.zip"]
    files += sorted((ROOT / "models" / "seeds").glob(f"{variant}-seed*.zip"))
    by_seed: dict[int, Path] = {}
    for path in files:
        seed = model_seed(path)
        if seed in by_seed:
            raise SystemExit(f"{path} and {by_seed[seed]} are both seed {seed} of {variant}")
        by_seed[seed] = path
    return dict(sorted(by_seed.items()))


def world_changes(model: Path) -> dict[str, Any]:
    """Where a model's own world differs from the default one (the placement aside): the
    test world's overrides, so that it decides as it was trained (with its beep price)."""
    default = to_dict(preset("paper"))
    own = to_dict(load_policy_or_baseline(str(model))[1])
    return {k: v for k, v in own.items() if v != default[k] and k != "placement"}


def validation_success(out: Path, model: Path) -> float:
    """Success on the shared validation cases, cached in OUT/validation.json by SHA-256."""
    path = out / "validation.json"
    cache = json.loads(path.read_text()) if path.is_file() else {}
    sha = model_sha256(model)
    if sha not in cache:
        policy, cfg, _ = load_policy_or_baseline(str(model))
        eps = run_validation_cases(policy, cfg, VAL_HUMANS, VAL_CASES, 0)
        cache[sha] = {"model": str(model.relative_to(ROOT))} | asdict(
            summarize(VAL_HUMANS, eps, cfg)
        )
        write_text_atomic(path, json.dumps(cache, indent=2) + "\n")
    return float(cache[sha]["success"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--workers", type=int, help="Ray workers on this machine")
    parser.add_argument("--out", default=str(ROOT / "docs" / "seeds"))
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    for variant in SHIPPED:
        models = seed_models(variant)
        per_seed = [
            results(
                out, variant, k, str(m), "uniform", args.episodes, args.workers, world_changes(m)
            )
            for k, m in models.items()
        ]
        val = {k: validation_success(out, m) for k, m in models.items()}
        shipped = next(k for k, m in models.items() if m.parent.name == "models")
        note = f"shipped: seed {shipped}; best on validation: seed {max(val, key=val.get)}"
        for row in over_seeds(per_seed):
            rows.append(
                {"policy": variant, **row, "validation_success": val, "shipped_seed": shipped}
                | {"models": {k: str(m.relative_to(ROOT)) for k, m in models.items()}}
                | {"note": note}
            )
    doc = {
        "episodes": args.episodes,
        "test_seed": 0,
        "humans": SIZES,
        "validation": {"cases": VAL_CASES, "humans": VAL_HUMANS, "seed": 0},
        "metrics": SEED_METRICS,
        "rows": rows,
    }
    write_text_atomic(out / "summary.json", json.dumps(doc, indent=2) + "\n")
    lines = [
        f"{args.episodes} test cases per crowd size (uniform placement, test seed 0), "
        "shielded; mean [95 % interval over the training seeds].",
        "",
        "| variant | humans | success | collision | time (s) | beeps |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r['policy']} | {r['humans']} | {seed_cells(r)} |")
    lines += [
        "",
        f"Validation success by seed ({VAL_CASES} shared validation cases, {VAL_HUMANS} humans):",
        "",
        "| variant | validation success by seed | |",
        "|---|---|---|",
    ]
    for r in rows[:: len(SIZES)]:
        val = ", ".join(f"seed {k}: {v:.3f}" for k, v in r["validation_success"].items())
        lines.append(f"| {r['policy']} | {val} | {r['note']} |")
    text = "\n".join(lines) + "\n"
    write_text_atomic(out / "summary.md", text)
    print(text)


if __name__ == "__main__":
    main()
