"""Ship E21's robust beep models (docs/experiments.md): for each world, the fine-tuning run
whose best validation (500 fixed cases shared among the randomised crowds) is highest ships
as `models/navformer-beep-robust.zip` (paper world) or `models/metric/navformer-beep-robust.zip`,
the others as `models/seeds/...-robust-seedK.zip`, each with its summary and with its own
decision rule written into the file (`elevnav.models.set_decision`): the observed lookahead
(what a robot sees) and the shield's margin (0.01 m in the metric world, 0.05 in the paper's
units; chosen on test seed 1 for the shipped models, benchmarks/robot_conditions.py).

Run: sh docs/experiments/e21/run.sh   (the runs, into runs/e21)
     python benchmarks/robust_models.py [--runs runs/e21]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from elevnav.io import write_text_atomic
from elevnav.models import set_decision

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {  # config name -> (shipped file, seed files' stem, the shield's margin)
    "navformer-beep-robust": ("models/navformer-beep-robust.zip", "navformer-beep-robust", 0.05),
    "metric-navformer-beep-robust": (
        "models/metric/navformer-beep-robust.zip",
        "metric-navformer-beep-robust",
        0.01,
    ),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", default=str(ROOT / "runs" / "e21"))
    args = parser.parse_args()
    for config, (shipped, stem, margin) in CONFIGS.items():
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
            out = ROOT / (shipped if run == best else f"models/seeds/{stem}-seed{seed}.zip")
            set_decision(run / "best.zip", out, rule)
            text = json.dumps(summaries[run] | {"run": run.name}, indent=2) + "\n"
            write_text_atomic(out.with_suffix(".summary.json"), text)
            score = summaries[run]["best"]["success"]
            print(f"{config} seed {seed}: best validation {score:.3f} -> {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
