"""Training with humans that step aside like people (issue: learning you can trust, step 6; E8).

The paper's beeped humans creep: ORCA's 5 s obstacle horizon keeps the one dead ahead of the
robot near its old place for 5.75 s. With `yield_time_horizon_obst = 0.5` they leave the
robot's corridor in 2.0 s, the least at their top speed (experiments/step_aside.py). E8 trains
both beep variants in that world (`yield`; 3 seeds each) and tests them against the same
recipe's models trained in the paper's world (`creep`; then shipped, now in
docs/experiments/e8/paper/) and orca-beep, on the same 1000 cases per crowd size (5-8 humans,
test seed 0, shielded): each model in its own world on both placements (uniform, door), and
in the other world on the uniform one.

People step aside by default since E8. E8's sarl-beep models are the shipped ones
(experiments/seeds.py's: models/VARIANT.zip and models/seeds/); its navformer-beep models,
shipped until E10's recipe replaced them, lie in docs/experiments/e8/navformer-beep-seedK.zip;
the paper-world ones in docs/experiments/e8/paper/VARIANT-seedK.zip (each with its summary).
Both worlds are named explicitly, so the figures do not depend on the default.

Each evaluation goes to docs/step-aside/KEY-K-PLACEMENT.json (a rerun evaluates only what is
missing; the paper's world on the uniform placement is read from experiments/seeds.py's and
placement.py's results where they have it); docs/step-aside/summary.json and summary.md give
the mean [95 % interval over training seeds] of every group, the E8 models minus the
paper-world ones paired by seed (each in its own world: the change a user of the default
would see; both in one world: what the training itself changes), and each E8 run's
validation (500 shared cases, 8 humans, its own world) with its minutes to 0.9 / 0.95 / 0.97.

Run: python experiments/step_aside_training.py [--episodes 1000] [--workers 2]
The E8 models come from (docs/experiments.md, E8):
  elevnav train VARIANT --set seed=K --set threads=1 --set sgd=fused-fp32 \\
      --set sgd_steps_per_episode=10 --set world.yield_time_horizon_obst=0.5
  (VARIANT: navformer-beep, sarl-beep; K = 0, 1, 2), each run's best.zip and summary.json
  copied to models/ (the best seed by validation: VARIANT.zip and VARIANT.summary.json) and
  models/seeds/VARIANT-seedK.zip and .summary.json (the others).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from placement import PLACEMENTS, SIZES, cached, results, seed_cells, test_world
from seeds import model_seed, seed_models

from elevnav.evaluation import SEED_METRICS, CrowdResult, over_seeds
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline
from elevnav.stats import UNBOUNDED, ci_text, mean_ci95

ROOT = Path(__file__).resolve().parents[1]
E8_MODELS = ROOT / "docs" / "experiments" / "e8"
PAPER_WORLD_MODELS = E8_MODELS / "paper"
PLACEMENT_RESULTS = ROOT / "docs" / "placement"
SEED_RESULTS = ROOT / "docs" / "seeds"
EARLIER = (SEED_RESULTS, PLACEMENT_RESULTS)
VARIANTS = ("navformer-beep", "sarl-beep")
WORLDS = {"creep": {"yield_time_horizon_obst": None}, "yield": {"yield_time_horizon_obst": 0.5}}
SEEDS = (0, 1, 2)
THRESHOLDS = ("0.9", "0.95", "0.97")

PerSeed = dict[int, list[CrowdResult]]
"""Training seed -> its results by crowd size."""


def paper_models(variant: str) -> dict[int, str]:
    """Training seed -> the paper-world model of E8's control group."""
    return {k: str(PAPER_WORLD_MODELS / f"{variant}-seed{k}.zip") for k in SEEDS}


def e8_models(variant: str) -> dict[int, str]:
    """Training seed -> E8 model file, checked to be E8's recipe: docs/experiments/e8/VARIANT-
    seedK.zip where a later recipe replaced them in models/ (navformer-beep, E10), else
    experiments/seeds.py's (the shipped ones)."""
    kept = sorted(E8_MODELS.glob(f"{variant}-seed*.zip"))
    models = {model_seed(m): str(m) for m in kept} or {
        k: str(m) for k, m in seed_models(variant).items()
    }
    for k, m in models.items():
        world = load_policy_or_baseline(m)[1]
        if world.yield_time_horizon_obst != WORLDS["yield"]["yield_time_horizon_obst"]:
            raise SystemExit(f"{m} (seed {k}) was not trained with people who step aside")
    return models


def run_group(
    out: Path,
    group: str,
    variant: str,
    models: dict[int, str],
    world: str,
    placement: str,
    episodes: int,
    workers: int | None,
) -> PerSeed:
    """Each model's results in one test world and placement: experiments/seeds.py's or
    placement.py's where they have them (the paper's world), else OUT/GROUP-VARIANT-WORLD-K-
    PLACEMENT.json (evaluated if it is not there yet)."""
    got = {}
    for k, m in models.items():
        name = f"{variant}-{k}-{placement}.json"
        cfg = test_world(placement, WORLDS[world])
        earlier = (cached(d / name, m, episodes, cfg) for d in EARLIER)
        got[k] = next((r for r in earlier if r is not None), None) or results(
            out, f"{group}-{variant}-{world}", k, m, placement, episodes, workers, WORLDS[world]
        )
    return got


OWN_WORLD = {"e8": "yield", "paper": "creep"}


def conditions(group: str) -> list[tuple[str, str]]:
    """(test world, placement) for a group's models: their own world on both placements, the
    other world on the uniform one."""
    own = OWN_WORLD[group]
    other = next(w for w in WORLDS if w != own)
    return [(own, p) for p in PLACEMENTS] + [(other, "uniform")]


def group_results(
    out: Path, variants: list[str], episodes: int, workers: int | None
) -> dict[tuple[str, ...], PerSeed]:
    """(group, policy, test world, placement) -> per-seed results, for every group and
    condition."""
    got: dict[tuple[str, ...], PerSeed] = {}
    for variant in variants:
        e8 = e8_models(variant)
        for world, placement in conditions("e8"):
            got["e8", variant, world, placement] = run_group(
                out, "e8", variant, e8, world, placement, episodes, workers
            )
        paper = paper_models(variant)
        for world, placement in conditions("paper"):
            got["paper", variant, world, placement] = run_group(
                out, "paper", variant, paper, world, placement, episodes, workers
            )
    for world in WORLDS:
        for placement in PLACEMENTS:
            got["baseline", "orca-beep", world, placement] = run_group(
                out, "baseline", "orca-beep", {0: "orca-beep"}, world, placement, episodes, workers
            )
    return got


def paired(a: PerSeed, b: PerSeed) -> list[dict]:
    """Success of `a` minus `b` over the training seeds both have, per crowd size."""
    seeds = sorted(set(a) & set(b))
    rows = []
    for i, n in enumerate(SIZES):
        diffs = [a[k][i].success - b[k][i].success for k in seeds]
        mean, ci = mean_ci95(diffs, UNBOUNDED)
        rows.append({"humans": n, "seeds": seeds, "diff": mean, "ci95": ci, "by_seed": diffs})
    return rows


def validation(variant: str, k: int, model: str) -> dict:
    """E8 run (variant, seed k, its model file): its best validation and its minutes to each
    threshold, from the run's summary beside the model."""
    summary = json.loads(Path(model).with_suffix(".summary.json").read_text())
    return {
        "variant": variant,
        "seed": k,
        "best": summary["best"],
        "minutes": summary["minutes"],
        "minutes_to_success": summary["minutes_to_success"],
        "by_1000": [v["success"] for v in summary["validation"]],
    }


LABELS = {"e8": "trained with humans that step aside (E8)", "paper": "trained in the paper's world"}
COMPARISONS = {
    "own world (E8 in yield minus paper-world in creep)": ("yield", "creep", PLACEMENTS),
    "both in the yield world": ("yield", "yield", ("uniform",)),
    "both in the creep world": ("creep", "creep", ("uniform",)),
}


def markdown(doc: dict) -> str:
    """summary.md: the groups, the paired differences and the E8 runs' validation."""
    lines = [
        f"{doc['episodes']} test cases per crowd size and placement (test seed 0), shielded; "
        "mean [95 % interval over the training seeds]. Test world `creep`: the paper's (beeped "
        "humans keep ORCA's 5 s obstacle horizon); `yield`: `yield_time_horizon_obst = 0.5`.",
        "",
        "| policy | training | test world | placement | humans | success | collision | "
        "time (s) | beeps |",
        "|---|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in doc["rows"]:
        lines.append(
            f"| {r['policy']} | {LABELS.get(r['group'], '')} | {r['world']} | {r['placement']} "
            f"| {r['humans']} | {seed_cells(r)} |"
        )
    lines += [
        "",
        "Success, E8 models minus the paper-world models, paired by training seed (mean [95 %]):",
        "",
        "| variant | comparison | placement | humans | seeds | difference | by seed |",
        "|---|---|---|---|---:|---:|---|",
    ]
    for d in doc["paired"]:
        lines.append(
            f"| {d['variant']} | {d['comparison']} | {d['placement']} | {d['humans']} | "
            f"{','.join(map(str, d['seeds']))} | "
            f"{ci_text(d['diff'], d['ci95'], 3, len(d['seeds']))} | "
            f"{' / '.join(f'{v:+.3f}' for v in d['by_seed'])} |"
        )
    lines += [
        "",
        "E8 runs' validation (500 shared cases, 8 humans, their own world), every 1000 episodes:",
        "",
        *validation_table(doc["e8_validation"], "variant"),
    ]
    return "\n".join(lines) + "\n"


def validation_table(runs: list[dict], first: str) -> list[str]:
    """Markdown rows of runs' `validation` dicts, the column `first` (a key of each) first; a
    threshold a run's summary does not keep (runs before 0.97 was tracked) shows as n/a."""
    lines = [
        f"| {first} | seed | best success (episode) | minutes to 0.9 / 0.95 / 0.97 | run minutes "
        "| validation by 1000 episodes |",
        "|---|---:|---|---|---:|---|",
    ]
    for v in runs:
        reached = v["minutes_to_success"]
        reach = " / ".join(
            "n/a" if t not in reached else "never" if reached[t] is None else f"{reached[t]:.1f}"
            for t in THRESHOLDS
        )
        lines.append(
            f"| {v[first]} | {v['seed']} | {v['best']['success']:.3f} "
            f"({v['best']['episode']}) | {reach} | {v['minutes']:.1f} | "
            f"{' '.join(f'{s:.2f}' for s in v['by_1000'])} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--workers", type=int, help="Ray workers on this machine")
    parser.add_argument("--out", default=str(ROOT / "docs" / "step-aside"))
    parser.add_argument(
        "--variants", default=",".join(VARIANTS), help="these beep variants only, e.g. sarl-beep"
    )
    args = parser.parse_args()
    variants = args.variants.split(",")
    if unknown := set(variants) - set(VARIANTS):
        raise SystemExit(f"unknown variants {sorted(unknown)}; choose from {', '.join(VARIANTS)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    got = group_results(out, variants, args.episodes, args.workers)
    if any(len(got["e8", v, "yield", "uniform"]) < len(SEEDS) for v in variants):
        raise SystemExit("evaluated the E8 models there are; the summary needs every seed")
    rows = [
        {"group": group, "policy": policy, "world": world, "placement": placement, **row}
        for (group, policy, world, placement), per_seed in sorted(
            got.items(), key=lambda item: (item[0][1], item[0][0], item[0][2], item[0][3])
        )
        for row in over_seeds(list(per_seed.values()))
    ]
    diffs = [
        {"variant": v, "comparison": name, "placement": p, **row}
        for v in variants
        for name, (w_e8, w_paper, placements) in COMPARISONS.items()
        for p in placements
        for row in paired(got["e8", v, w_e8, p], got["paper", v, w_paper, p])
    ]
    doc = {
        "episodes": args.episodes,
        "test_seed": 0,
        "humans": SIZES,
        "worlds": WORLDS,
        "metrics": SEED_METRICS,
        "rows": rows,
        "paired": diffs,
        "e8_validation": [validation(v, k, m) for v in variants for k, m in e8_models(v).items()],
    }
    write_text_atomic(out / "summary.json", json.dumps(doc, indent=2) + "\n")
    text = markdown(doc)
    write_text_atomic(out / "summary.md", text)
    print(text)


if __name__ == "__main__":
    main()
