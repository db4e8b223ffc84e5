"""E31's table: per world, arm (base: the paper's collision price; price: -2.5 in the world the
lookahead predicts) and shield, per crowd size the mean and 95 % interval over the paper
world's 3 seeds (the metric world: its one file, Wilson intervals are in the JSON's cases)
of success, collision, last-step collisions, collisions the robot caused and episodes within
1 % of a radius (1 cm) of someone, and the shield's overrides per 1000 decisions; then the
price's effect on success at the largest size, paired by seed. The shielded base arm is E27's
result files.

Run: python docs/experiments/e31/table.py
"""

from __future__ import annotations

import json
from pathlib import Path

from elevnav.evaluation.metrics import metric_ci95
from elevnav.stats import ci_text, mean_ci95

HERE = Path(__file__).resolve().parent
E27 = HERE.parent / "e27"
METRICS = (
    "success",
    "collision",
    "collision_last_step",
    "collision_robot",
    "close_001",
    "overrides",
)
SEEDS = {"paper": (0, 1, 2), "metric": (0,)}


def path(world: str, seed: int, arm: str, shield: str) -> Path:
    """A result file of E31 (E27's for the shielded base arm)."""
    if arm == "base" and shield == "on":
        return E27 / (
            "metric-search-margin.json" if world == "metric" else f"search-margin-seed{seed}.json"
        )
    return HERE / f"{world}-seed{seed}-{arm}-{shield}.json"


def results(world: str, arm: str, shield: str) -> list[list[dict]]:
    """Each seed's result rows (per crowd size) of one arm; [] while any is missing."""
    files = [path(world, s, arm, shield) for s in SEEDS[world]]
    if not all(f.is_file() for f in files):
        return []
    return [json.loads(f.read_text())["results"] for f in files]


def main() -> None:
    for world in SEEDS:
        for shield in ("on", "off"):
            for arm in ("base", "price"):
                runs = results(world, arm, shield)
                if not runs:
                    continue
                print(f"\n{world}, {arm}, shield {shield}, {len(runs)} seed(s)")
                for metric in METRICS:
                    cells = []
                    for i, row in enumerate(runs[0]):
                        mean, ci = metric_ci95(metric, [run[i][metric] for run in runs])
                        cells.append(f"{row['humans']}: {ci_text(mean, ci, 3, len(runs))}")
                    print(f"  {metric}: " + "; ".join(cells))
            base, price = results(world, "base", shield), results(world, "price", shield)
            if len(base) == len(price) > 1:
                diff = [p[-1]["success"] - b[-1]["success"] for p, b in zip(price, base)]
                mean, ci = mean_ci95(diff)
                n = base[0][-1]["humans"]
                print(f"price - base, success at {n} (shield {shield}): {ci_text(mean, ci, 3, 3)}")


if __name__ == "__main__":
    main()
