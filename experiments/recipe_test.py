"""A training recipe's seeds tested against another's (by default E8's), paired by seed.

An arm is one variant's models of another recipe in the default world (people who step
aside), one per seed, each run's summary beside it (FILE.summary.json): by default the arm's
folder's VARIANT-seedK.zip, or any files (`--models`, e.g. the shipped models/VARIANT.zip
and models/seeds/). It is tested like the shipped models (experiments/seeds.py):
the same 1000 cases per crowd size (5-8 humans, test seed 0, shielded) on both placements
(uniform, door; `--placements uniform` for variants without the beep, for which up to a third of
the door crowds are blocked), each model in its own world. A group's variant is its models'
(their meta.json's), so an arm may be paired with another variant's seeds (E15: navformer
against sarl). The reference is E8's recipe (shipped until
E10), its results read where step_aside_training.py wrote them (evaluated into docs/step-aside/
if missing), or another arm (`--reference NAME=FILE,...` with `--reference-results DIR`, e.g.
an arm tested before: its results are read there by name, so nothing is evaluated twice).
The arm's results go to ARM/results/. ARM/test.json and test.md (`--out NAME`: ARM/NAME.json
and .md) give both groups' mean [95 %
interval over seeds], the arm minus the reference paired by seed, and every run's
validation (500 shared cases, 8 humans, on the placement it trained on) with its minutes to
0.9 / 0.95 / 0.97.

Run: python experiments/recipe_test.py ARM [--models FILE,...] [--variant navformer-beep]
     [--reference NAME=FILE,... --reference-results DIR] [--placements uniform,door]
     [--out test] [--episodes 1000] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from placement import PLACEMENTS, SIZES, seed_cells
from seeds import VARIANTS, model_seed, model_variant
from step_aside_training import (
    SEEDS,
    PerSeed,
    e8_models,
    paired,
    run_group,
    validation,
    validation_table,
)

from elevnav.evaluation import SEED_METRICS, over_seeds
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline
from elevnav.stats import ci_text
from elevnav.world.config import WorldConfig

ROOT = Path(__file__).resolve().parents[1]
E8_RESULTS = ROOT / "docs" / "step-aside"


def seeded(files: list[Path]) -> dict[int, str]:
    """Training seed (from each model's meta.json) -> its model file, in seed order."""
    if missing := [str(m) for m in files if not m.exists()]:
        raise SystemExit(f"no model file {', '.join(missing)}")
    models = {model_seed(m): str(m) for m in files}
    return {k: models[k] for k in sorted(models)}


def compared_world(model: str) -> WorldConfig:
    """The world a model was trained in, but for what the test sets or cannot meet: the
    placement (set by the test; E12 trains on `mixed`) and, for a variant without the beep,
    the horizon of humans who responded to one (no human ever does)."""
    world = replace(load_policy_or_baseline(model)[1], placement="uniform")
    return (
        world
        if model_variant(Path(model)).endswith("-beep")
        else replace(world, yield_time_horizon_obst=None)
    )


def arm_models(files: list[Path], reference: dict[int, str], name: str) -> dict[int, str]:
    """Training seed -> the arm's model file, checked to be a seed of each of the reference's
    (`name`), of one variant, and to be trained in the reference's world (`compared_world`:
    so the arm's differences are its recipe's or its variant's, not a world's)."""
    models = seeded(files)
    if list(models) != sorted(reference):
        raise SystemExit(f"the arm's seeds {list(models)} are not {name}'s {sorted(reference)}")
    group_variant(models)
    world = compared_world(reference[min(reference)])
    for k, m in models.items():
        if compared_world(m) != world:
            raise SystemExit(f"{m} (seed {k}) was trained in another world than {name}'s")
    return models


def group_variant(models: dict[int, str]) -> str:
    """The one variant of a group's models."""
    names = sorted({model_variant(Path(m)) for m in models.values()})
    if len(names) != 1:
        raise SystemExit(f"a group's models must be of one variant, got {', '.join(names)}")
    return names[0]


def markdown(doc: dict) -> str:
    """test.md: both groups, the paired differences and every run's validation."""
    lines = [
        f"{doc['episodes']} test cases per crowd size and placement (test seed 0), shielded, "
        "each model in its own world (the default); mean [95 % interval over the training "
        "seeds].",
        "",
        "| group | variant | placement | humans | success | collision | time (s) | beeps |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in doc["rows"]:
        lines.append(
            f"| {r['group']} | {doc['variants'][r['group']]} | {r['placement']} | {r['humans']} "
            f"| {seed_cells(r)} |"
        )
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
        "Validation (the 500 cases every run validates on, 8 humans, on the placement it "
        "trained on), every 1000 episodes:",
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
    parser.add_argument(
        "--variant",
        default="navformer-beep",
        choices=VARIANTS,
        help="the default arm's files' (ARM/VARIANT-seedK.zip) and E8 reference's variant",
    )
    parser.add_argument("--placements", default=",".join(PLACEMENTS), help="comma-separated")
    parser.add_argument("--out", default="test", help="ARM/OUT.json and .md")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--workers", type=int, help="Ray workers on this machine")
    parser.add_argument(
        "--reference", help="the recipe to pair with, NAME=FILE,FILE,... (default: E8's models)"
    )
    parser.add_argument(
        "--reference-results",
        type=Path,
        default=E8_RESULTS,
        help="where the reference's results are (read if there, else evaluated into it)",
    )
    args = parser.parse_args()
    name = args.arm.name
    placements = args.placements.split(",")
    if unknown := set(placements) - set(PLACEMENTS):
        raise SystemExit(f"unknown placement {', '.join(sorted(unknown))}: not in {PLACEMENTS}")
    if args.reference:
        reference, _, ref_files = args.reference.partition("=")
        ref_key = reference
        ref = seeded([Path(f) for f in ref_files.split(",")])
    else:
        reference, ref_key, ref = "E8's recipe", "e8", e8_models(args.variant)
    files = (
        [Path(f) for f in args.models.split(",")]
        if args.models
        else [args.arm / f"{args.variant}-seed{k}.zip" for k in SEEDS]
    )
    models = {reference: ref, name: arm_models(files, ref, reference)}
    variants = {group: group_variant(m) for group, m in models.items()}
    out = {reference: args.reference_results, name: args.arm / "results"}
    for folder in out.values():
        folder.mkdir(parents=True, exist_ok=True)
    key = {reference: ref_key, name: name}
    got: dict[tuple[str, str], PerSeed] = {
        (group, p): run_group(
            out[group], key[group], variants[group], m, "yield", p, args.episodes, args.workers
        )
        for group, m in models.items()
        for p in placements
    }
    doc = {
        "variants": variants,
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
            for p in placements
            for row in paired(got[name, p], got[reference, p])
        ],
        "validation": [
            {"group": group} | validation(variants[group], k, model)
            for group, m in models.items()
            for k, model in m.items()
        ],
    }
    write_text_atomic(args.arm / f"{args.out}.json", json.dumps(doc, indent=2) + "\n")
    text = markdown(doc)
    write_text_atomic(args.arm / f"{args.out}.md", text)
    print(text)


if __name__ == "__main__":
    main()
