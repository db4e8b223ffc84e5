"""The metric world's learned models over seeds, beside the baselines (issue: a TurtleBot in
the paper's real elevator).

Each group is a sweep folder's trials (one per training seed): every trial's best.zip is
evaluated on the same 1000 test cases per crowd size (1-4 humans, test seed 0), and each
figure is reported as the mean over the training seeds with its 95 % interval (Student's t).
Writes docs/metric-results.json and docs/metric-results.md.

With --ship, the best seed's best.zip of the two unicycle groups (highest best validation
success in its summary.json) becomes models/metric/navformer-beep.zip and navformer.zip, with
its summary beside it.

Run: python experiments/metric_models.py [--episodes 1000] [--ship]
The groups come from (docs/experiments.md, "metric"):
  elevnav sweep metric-navformer-beep --seeds 0,1,2 --set world.kinematics=unicycle,holonomic \
      --out sweeps/metric-nb
  elevnav sweep metric-navformer --seeds 0,1,2 --out sweeps/metric-n
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from elevnav.evaluation import SEED_METRICS, evaluate, over_seeds
from elevnav.io import write_bytes_atomic, write_text_atomic
from elevnav.policies import load_policy_or_baseline
from elevnav.stats import ci_text
from elevnav.world.config import preset

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {"navformer-beep, unicycle": "navformer-beep", "navformer, unicycle": "navformer"}
GROUPS = {
    "navformer-beep, unicycle": ("metric-nb", "world.kinematics=unicycle"),
    "navformer-beep, holonomic": ("metric-nb", "world.kinematics=holonomic"),
    "navformer, unicycle": ("metric-n", ""),
}


def ship(runs: list[Path], name: str) -> None:
    """models/metric/NAME.zip: the best.zip of the run with the best validation success."""
    summaries = {run: json.loads((run / "summary.json").read_text()) for run in runs}
    best = max(runs, key=lambda run: summaries[run]["best"]["success"])
    folder = ROOT / "models" / "metric"
    folder.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(folder / f"{name}.zip", (best / "best.zip").read_bytes())
    text = json.dumps(summaries[best] | {"run": best.name}, indent=2) + "\n"
    write_text_atomic(folder / f"{name}.summary.json", text)
    print(f"shipped {best.name} as models/metric/{name}.zip", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--sweeps", default=str(ROOT / "sweeps"))
    parser.add_argument("--ship", action="store_true", help="copy the best seeds to models/")
    args = parser.parse_args()
    sizes = list(range(preset("metric").crowd[0], preset("metric").crowd[1] + 1))
    rows: list[dict] = []
    for label, (folder, tag) in GROUPS.items():
        runs = sorted(
            p for p in (Path(args.sweeps) / folder / "trials").glob("*") if p.name.endswith(tag)
        )
        if args.ship and label in SHIPPED:
            ship(runs, SHIPPED[label])
        per_seed = []
        for run in runs:
            policy, cfg, _ = load_policy_or_baseline(str(run / "best.zip"))
            per_seed.append(evaluate(policy, cfg, sizes, args.episodes, 0, progress=False))
            print(f"{label}: {run.name} evaluated", flush=True)
        for row in over_seeds(per_seed):
            rows.append({"policy": label, **row, "runs": [r.name for r in runs]})
    for kinematics in ("unicycle", "holonomic"):
        cfg = preset("metric", kinematics=kinematics)
        for name in ("orca", "orca-beep"):
            policy, _, _ = load_policy_or_baseline(name, cfg)
            for r in evaluate(policy, cfg, sizes, args.episodes, 0, progress=False):
                rows.append(
                    {"policy": f"{name}, {kinematics}", "humans": r.humans, "seeds": 0}
                    | {m: getattr(r, m) for m in SEED_METRICS}
                )
    doc = {"episodes": args.episodes, "test_seed": 0, "rows": rows}
    write_text_atomic(ROOT / "docs" / "metric-results.json", json.dumps(doc, indent=2) + "\n")
    lines = [
        f"Metric world, {args.episodes} test cases per crowd size (test seed 0). Learned "
        "models: mean over 3 training seeds [95 % interval]; baselines: one deterministic run.",
        "",
        "| policy | humans | success | collision | timeout | time (s) | beeps |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]

    def cell(row: dict, m: str, digits: int) -> str:
        return ci_text(row[m], row.get(f"{m}_ci95"), digits, row["seeds"])

    for row in rows:
        lines.append(
            f"| {row['policy']} | {row['humans']} | {cell(row, 'success', 3)} | "
            f"{cell(row, 'collision', 3)} | {cell(row, 'timeout', 3)} | {cell(row, 'time', 2)} | "
            f"{cell(row, 'beeps', 2)} |"
        )
    text = "\n".join(lines) + "\n"
    write_text_atomic(ROOT / "docs" / "metric-results.md", text)
    print(text)


if __name__ == "__main__":
    main()
