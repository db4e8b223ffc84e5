"""E29's table: the shipped -searched files by their own rule (E27's held-out runs) against the
same files deciding through a Navigator that may also predict the people as social-force
walkers who see the robot (`run.sh`), in the nominal crowd and issue 32's held-out crowds.

One model per world (metric at 4 people, paper world at 8), the development cases (test seed
0, 1000); each cell: success [95 % Wilson interval over cases] / collision / beeps per
episode; a condition not yet run is left out.

Run: python docs/experiments/e29/table.py
"""

from __future__ import annotations

from pathlib import Path

from elevnav.evaluation.report import results_by_size
from elevnav.stats import wilson

HERE = Path(__file__).resolve().parent
E27 = HERE.parent / "e27"
WORLDS = {
    "metric": (4, E27 / "metric-search-margin.json"),
    "paper": (8, E27 / "search-margin-seed1.json"),
}
"""world -> (people, the nominal crowd's result file of the file's own rule)."""
CONDITIONS = (
    "nominal",
    "visible",
    "compliance-0.5",
    "delay-1s",
    "social-force",
    "door-turn",
    "noisy",
    "noisy-tracked",
)


def cell(path: Path, humans: int, last: str = "beeps") -> str:
    """success [interval] / collision / `last` (beeps per episode or timeout) of `path`'s row
    for `humans` ('-': not run)."""
    if not path.exists():
        return "-"
    row = results_by_size(path)[humans]
    low, high = wilson(row["success"], row["episodes"])
    tail = f"{row[last]:.2f}" if last == "beeps" else f"{row[last]:.3f}"
    return f"{row['success']:.3f} [{low:.3f}, {high:.3f}] / {row['collision']:.3f} / {tail}"


def main() -> None:
    print("| world | condition | the file's rule | + social-force candidate |")
    print("|---|---|---|---|")
    for world, (humans, nominal) in WORLDS.items():
        for condition in CONDITIONS:
            mine = HERE / f"{world}-{condition}.json"
            base = nominal if condition == "nominal" else E27 / f"heldout-{world}-{condition}.json"
            if mine.exists() and base.exists():
                cells = (cell(base, humans), cell(mine, humans))
                print(f"| {world}, {humans} | {condition} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
