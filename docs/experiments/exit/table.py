"""E22, E23 and E24's tables over seeds: each exit model's development results (the files
`{stem}-seed{k}.{placement}.json` beside this script, written by `elevnav evaluate ... --json`;
`landing-`: two of 7-10 people waiting on the landing)
as the mean and 95 % interval over its seeds per crowd size, success and collision.

Run: python docs/experiments/exit/table.py
"""

from __future__ import annotations

import json
from pathlib import Path

from elevnav.evaluation.metrics import metric_ci95
from elevnav.stats import ci_text

HERE = Path(__file__).resolve().parent


def main() -> None:
    stems = ("navformer-beep", "metric-navformer-beep", "landing-navformer-beep")
    for stem in (*stems, "navformer", "metric-navformer"):
        for placement in ("uniform", "door", "landing-uniform", "landing-door"):
            files = sorted(HERE.glob(f"{stem}-seed*.{placement}.json"))
            if not files:
                continue
            runs = [json.loads(f.read_text())["results"] for f in files]
            sizes = [r["humans"] for r in runs[0]]
            print(f"\n{stem}, {placement}, {len(runs)} seeds ({', '.join(f.name for f in files)})")
            for metric in ("success", "collision"):
                cells = []
                for i, n in enumerate(sizes):
                    mean, ci = metric_ci95(metric, [run[i][metric] for run in runs])
                    cells.append(f"{n}: {ci_text(mean, ci, 3, len(runs))}")
                print(f"  {metric}: " + "; ".join(cells))


if __name__ == "__main__":
    main()
