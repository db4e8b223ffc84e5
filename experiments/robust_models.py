"""E21's fine-tuned beep models (docs/experiments.md): for each world, the fine-tuning run
whose best validation (500 fixed cases shared among the randomised crowds) is highest becomes
`docs/experiments/e21/navformer-beep-robust.zip` (paper world) or
`docs/experiments/e21/metric-navformer-beep-robust.zip`, the others
`docs/experiments/e21/seeds/...-seedK.zip`, each with its summary and with its own decision
rule written into the file (`elevnav.models.set_decision`): the observed lookahead (what a
robot sees) and the shield's margin (0.01 m in the metric world, 0.05 in the paper's units;
chosen on test seed 1 for the shipped models, experiments/robot_conditions.py). They are not
shipped: on the held-out tests they are no better than the models they started from.

Run: sh docs/experiments/e21/run.sh   (the runs, into runs/e21)
     python experiments/robust_models.py [--runs runs/e21]
     python experiments/robot_conditions.py --seeds --models FILE \
         --json docs/experiments/e21/robot-conditions-W.json   # W = metric, paper
     python experiments/robust_models.py --table   # each condition: the model it started from
                                                  # against its fine-tunings, one rule
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from elevnav.evaluation.metrics import metric_ci95
from elevnav.io import write_text_atomic
from elevnav.models import set_decision

ROOT = Path(__file__).resolve().parents[1]
E21 = "docs/experiments/e21"
CONFIGS = {  # config name (the seed files' stem) -> (the best run's file, the shield's margin)
    "navformer-beep-robust": (f"{E21}/navformer-beep-robust.zip", 0.05),
    "metric-navformer-beep-robust": (f"{E21}/metric-navformer-beep-robust.zip", 0.01),
}


TABLES = {  # fine-tuned file -> (the file it started from, the fine-tunings' rows)
    f"{E21}/metric-navformer-beep-robust.zip": (
        "models/metric/navformer-beep.zip",
        f"{E21}/robot-conditions-metric.json",
    ),
    f"{E21}/navformer-beep-robust.zip": (
        "models/navformer-beep.zip",
        f"{E21}/robot-conditions-paper.json",
    ),
}
RULE = "observed+margin"


def table() -> str:
    """Per world and condition (largest crowd): success / collision of the model each run
    started from and of the fine-tunings (mean and 95 % interval over their seeds), under
    the rule the fine-tunings decide by."""
    base_rows = json.loads((ROOT / "docs" / "robot-conditions.json").read_text())["rows"]
    out = [
        "| world | condition | started from: success / collision | fine-tuned: seeds "
        "| success | collision |",
        "|---|---|---|---:|---|---|",
    ]
    for tuned, (start, rows_file) in TABLES.items():
        path = ROOT / rows_file
        if not path.is_file():
            continue
        rows = [r for r in json.loads(path.read_text())["rows"] if r["rule"] == RULE]
        for condition in dict.fromkeys(r["condition"] for r in rows):
            mine = [r["results"][-1] for r in rows if r["condition"] == condition]
            base = [
                r["results"][-1]
                for r in base_rows
                if r["model"] == start and r["condition"] == condition and r["rule"] == RULE
            ]
            cells = []
            for metric in ("success", "collision"):
                mean, (lo, hi) = metric_ci95(metric, [r[metric] for r in mine])
                cells.append(f"{mean:.3f} [{lo:.3f}, {hi:.3f}]" if len(mine) > 1 else f"{mean:.3f}")
            was = f"{base[0]['success']:.3f} / {base[0]['collision']:.3f}" if base else "-"
            world = "metric, 4" if "metric" in tuned else "paper, 8"
            out.append(f"| {world} | {condition} | {was} | {len(mine)} | {' | '.join(cells)} |")
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", default=str(ROOT / "runs" / "e21"))
    parser.add_argument("--table", action="store_true", help="print the comparison instead")
    args = parser.parse_args()
    if args.table:
        print(table())
        return
    for config, (shipped, margin) in CONFIGS.items():
        runs = sorted(
            run
            for run in Path(args.runs).glob(f"*__{config}__*")
            if (run / "summary.json").is_file()
        )
        if not runs:
            print(f"{config}: no finished run in {args.runs}")
            continue
        summaries = {run: json.loads((run / "summary.json").read_text()) for run in runs}
        best = max(runs, key=lambda run: tuple(summaries[run]["best"]["score"]))
        rule = {"lookahead_model": "observed", "shield_margin": margin}
        for run in runs:
            seed = summaries[run]["seed"]
            out = ROOT / (shipped if run == best else f"{E21}/seeds/{config}-seed{seed}.zip")
            set_decision(run / "best.zip", out, rule)
            text = json.dumps(summaries[run] | {"run": run.name}, indent=2) + "\n"
            write_text_atomic(out.with_suffix(".summary.json"), text)
            score = summaries[run]["best"]["success"]
            print(f"{config} seed {seed}: best validation {score:.3f} -> {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
