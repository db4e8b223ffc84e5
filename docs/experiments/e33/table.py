"""E33's table: the -searched rule 3 deep (`eval.sh`) against 2 deep (E27's `search-margin`
runs, the same rule without the collision price, which E31 found changes nothing shielded;
unshielded, E31's `price-off` runs), navformer-beep's 3 seeds on the development cases (test
seed 0), per crowd size, for the crowd by the door at 8 humans and unshielded at 8: success
mean [95 % interval over seeds] / mean collision, and 3 deep minus 2 deep paired by seed; a
crowd not yet run by every seed is left out.

Run: python docs/experiments/e33/table.py
"""

from __future__ import annotations

from pathlib import Path

from elevnav.evaluation.report import paired_cell, results_by_size, seeds_cell

EXPERIMENTS = Path(__file__).resolve().parents[1]
SEEDS = (0, 1, 2)
CROWDS = {
    "uniform": (
        ["e33/seed{s}-depth3-small.json", "e33/seed{s}-depth3.json"],
        "e27/search-margin-seed{s}.json",
    ),
    "door": (["e33/door-seed{s}-depth3.json"], "e27/door-search-margin-seed{s}.json"),
    "uniform, unshielded": (["e33/seed{s}-depth3-off.json"], "e31/paper-seed{s}-price-off.json"),
}
"""crowd -> (3-deep result files per seed, the 2-deep one), under docs/experiments/."""


def runs(names: list[str]) -> list[dict[int, dict]]:
    """Each seed's rows by crowd size, merged over `names`; [] while any file is missing."""
    files = [[EXPERIMENTS / n.format(s=s) for n in names] for s in SEEDS]
    if not all(f.is_file() for seed in files for f in seed):
        return []
    return [{h: r for f in seed for h, r in results_by_size(f).items()} for seed in files]


def main() -> None:
    print("| crowd | humans | 3 deep | 2 deep | 3 - 2, paired |")
    print("|---|---|---|---|---|")
    for crowd, (deep_names, base_name) in CROWDS.items():
        deep, base = runs(deep_names), runs([base_name])
        if not deep or not base:
            continue
        for humans in sorted(deep[0]):
            cells = (seeds_cell(deep, humans), seeds_cell(base, humans))
            paired = paired_cell(deep, base, humans)
            print(f"| {crowd} | {humans} | {' | '.join(cells)} | {paired} |")


if __name__ == "__main__":
    main()
