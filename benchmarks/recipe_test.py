"""A training recipe's seeds tested against E8's recipe (shipped until E10), paired by seed.

An arm is one variant's models of another recipe in the default world (people who step
aside), one per seed, each run's summary beside it (FILE.summary.json): by default the arm's
folder's VARIANT-seedK.zip, or any files (`--models`, e.g. the shipped models/VARIANT.zip
and models/seeds/). It is tested like the shipped models (benchmarks/seeds.py):
the same 1000 cases per crowd size (5-8 humans, test seed 0, shielded) on both placements
(uniform, door), each model in its own world. E8's results are read where
step_aside_training.py wrote them (evaluated into docs/step-aside/ if missing);
the arm's go to ARM/results/ (`--e8-results` puts E8's elsewhere, e.g. for another
--episodes). ARM/test.json and test.md give both groups' mean [95 % interval over seeds],
the arm minus E8's recipe paired by seed, and every run's
validation (500 shared cases, 8 humans) with its minutes to 0.9 / 0.95 / 0.97.

Run: python benchmarks/recipe_test.py ARM [--models FILE,...] [--variant navformer-beep]
     [--episodes 1000] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from placement import PLACEMENTS, SIZES, seed_cells
from seeds import model_seed
from step_aside_training import (
    SEEDS,
    VARIANTS,
    PerSeed,
    e8_models,
    paired,
    run_group,
    validation,
    validation_table,
)

from elevnav.evaluation import SEED_METRICS, load_policy_or_baseline, over_seeds
from elevnav.io import write_text_atomic
from elevnav.stats import ci_text

ROOT = Path(__file__).resolve().parents[1]
E8_RESULTS = ROOT / "docs" / "step-aside"


def arm_models(files: list[Path], e8: dict[int, str]) -> dict[int, str]:
    """Training seed -> the arm's model file (its seed from its meta.json), checked to be a
    seed of each of E8's and to be trained in its world but for the placement, which the test
    sets (so the arm's differences are its recipe's, not a world's; E12 trains on `mixed`)."""
    if missing := [str(m) for m in files if not m.exists()]:
        raise SystemExit(f"no model file {', '.join(missing)}")
    models = {model_seed(m): m for m in files}
    if sorted(models) != sorted(e8):
        raise SystemExit(f"the arm's seeds {sorted(models)} are not E8's {sorted(e8)}")
    world = load_policy_or_baseline(e8[0])[1]
    for k, m in models.items():
        if replace(load_policy_or_baseline(str(m))[1], placement=world.placement) != world:
            raise SystemExit(f"{m} (seed {k}) was trained in another world than {e8[0]}")
    return {k: str(models[k]) for k in sorted(models)}


def markdown(doc: dict) -> str:
    """test.md: both groups, the paired differences and every run's validation."""
    lines = [
        f"{doc['episodes']} test cases per crowd size and placement (test seed 0), shielded, "
        "each model in its own world (the default); mean [95 % interval over the training "
        "seeds].",
        "",
        "| group | placement | humans | success | collision | time (s) | beeps |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in doc["rows"]:
        lines.append(f"| {r['group']} | {r['placement']} | {r['humans']} | {seed_cells(r)} |")
    lines += [
        "",
        f"Success, {doc['arm']} minus {doc['reference']}, paired by training seed:",
        "",
        "| placement | humans | seeds | difference | by seed |",
        "|---|---:|---:|---:|---|",
    ]
    for d in doc["paired"]:
        lines.append(
            f"| {d['placement']} | {d['humans']} | {','.join(map(str, d['seeds']))} | "
            f"{ci_text(d['diff'], d['ci95'], 3, len(d['seeds']))} | "
            f"{' / '.join(f'{v:+.3f}' for v in d['by_seed'])} |"
        )
    lines += [
        "",
        "Validation (500 shared cases, 8 humans), every 1000 episodes:",
        "",
        *validation_table(doc["validation"], "group"),
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("arm", type=Path, help="the arm's folder (its name names it)")
    parser.add_argument(
        "--models", help="its model files, FILE,FILE,... (default: ARM/VARIANT-seedK.zip, K=0-2)"
    )
    parser.add_argument("--variant", default="navformer-beep", choices=VARIANTS)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--workers", type=int, help="Ray workers on this machine")
    parser.add_argument(
        "--e8-results",
        type=Path,
        default=E8_RESULTS,
        help="where E8's results are (read if there, else evaluated into it)",
    )
    args = parser.parse_args()
    reference, name = "E8's recipe", args.arm.name
    e8 = e8_models(args.variant)
    files = (
        [Path(f) for f in args.models.split(",")]
        if args.models
        else [args.arm / f"{args.variant}-seed{k}.zip" for k in SEEDS]
    )
    models = {reference: e8, name: arm_models(files, e8)}
    out = {reference: args.e8_results, name: args.arm / "results"}
    for folder in out.values():
        folder.mkdir(parents=True, exist_ok=True)
    key = {reference: "e8", name: name}
    got: dict[tuple[str, str], PerSeed] = {
        (group, p): run_group(
            out[group], key[group], args.variant, m, "yield", p, args.episodes, args.workers
        )
        for group, m in models.items()
        for p in PLACEMENTS
    }
    doc = {
        "variant": args.variant,
        "arm": name,
        "reference": reference,
        "episodes": args.episodes,
        "test_seed": 0,
        "humans": SIZES,
        "metrics": SEED_METRICS,
        "rows": [
            {"group": group, "placement": p, **row}
            for (group, p), per_seed in got.items()
            for row in over_seeds(list(per_seed.values()))
        ],
        "paired": [
            {"placement": p, **row}
            for p in PLACEMENTS
            for row in paired(got[name, p], got[reference, p])
        ],
        "validation": [
            {"group": group} | validation(args.variant, k, model)
            for group, m in models.items()
            for k, model in m.items()
        ],
    }
    write_text_atomic(args.arm / "test.json", json.dumps(doc, indent=2) + "\n")
    text = markdown(doc)
    write_text_atomic(args.arm / "test.md", text)
    print(text)


if __name__ == "__main__":
    main()
