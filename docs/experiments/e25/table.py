"""E25's table: each arm's development results over its 3 seeds (the files
`{arm}-seed{k}.{shield,noshield}.json` beside this script, written by eval.sh), per crowd
size the mean and 95 % interval over the seeds of success, collision, last-step collisions
and the shield's overrides per 1000 decisions (shielded: the share of them at the time limit);
and each arm's success at 8 humans minus the base arm's, paired by seed.

Run: python docs/experiments/e25/table.py
"""

from __future__ import annotations

import json
from pathlib import Path

from elevnav.evaluation.metrics import metric_ci95
from elevnav.stats import ci_text, mean_ci95

HERE = Path(__file__).resolve().parent
ARMS = ("base", "price", "safe")
METRICS = ("success", "collision", "collision_last_step", "overrides", "overrides_at_limit")


def results(arm: str, shield: str) -> list[list[dict]]:
    files = sorted(HERE.glob(f"{arm}-seed*.{shield}.json"))
    return [json.loads(f.read_text())["results"] for f in files]


def main() -> None:
    for shield in ("shield", "noshield"):
        for arm in ARMS:
            runs = results(arm, shield)
            if not runs:
                continue
            print(f"\n{arm}, {shield}ed, {len(runs)} seeds")
            for metric in METRICS:
                cells = []
                for i, row in enumerate(runs[0]):
                    values = [run[i][metric] for run in runs]
                    if any(v is None for v in values):
                        cells.append(f"{row['humans']}: -")
                        continue
                    mean, ci = metric_ci95(metric, values)
                    digits = 2 if metric == "overrides" else 3
                    cells.append(f"{row['humans']}: {ci_text(mean, ci, digits, len(runs))}")
                print(f"  {metric}: " + "; ".join(cells))
        base = results("base", shield)
        for arm in ARMS[1:]:
            runs = results(arm, shield)
            if len(runs) == len(base) > 1:
                diff = [r[-1]["success"] - b[-1]["success"] for r, b in zip(runs, base)]
                mean, ci = mean_ci95(diff)
                print(f"{arm} - base, success at 8 ({shield}ed): {ci_text(mean, ci, 3, len(diff))}")


if __name__ == "__main__":
    main()
