"""E27's tables: navformer-beep's 3 seeds deciding on the observed crowd model, one step ahead
and by a search 2 deep over the 4 best actions (with and without a shield margin of 0.05),
against the files' own rule (one step, the exact crowd model; uniform: E25's base arm).

Every row: the development cases (test seed 0, 1000 per size), shielded; uniform placement at
5-8 humans, then the crowd by the door at 8. A cell is the mean success over the 3 seeds with
its 95 % interval (Student's t), then the mean collision rate; the paired rows subtract by
training seed.

Run: python docs/experiments/e27/table.py
"""

from __future__ import annotations

from pathlib import Path

from elevnav.evaluation.report import paired_cell, results_by_size, seeds_cell

HERE = Path(__file__).resolve().parent
EXACT = "one step, exact (the files' rule)"
RULES = {
    "one step, observed": "onestep",
    "2 deep, beam 4, observed": "search",
    "2 deep, beam 4, observed, margin 0.05": "search-margin",
}
"""row -> the stem of its result files (eval.sh's RULE)."""
SETS = {
    "uniform": ((5, 6, 7, 8), "", sorted((HERE.parent / "e25").glob("base-seed*.shield.json"))),
    "the crowd by the door": ((8,), "door-", sorted(HERE.glob("door-exact-seed*.json"))),
}
"""placement -> (crowd sizes, eval.sh's RULE prefix, the exact rule's files)."""
PAIRED = [
    ("one step, observed", EXACT),
    ("2 deep, beam 4, observed", "one step, observed"),
    ("2 deep, beam 4, observed", EXACT),
    ("2 deep, beam 4, observed, margin 0.05", "2 deep, beam 4, observed"),
    ("2 deep, beam 4, observed, margin 0.05", EXACT),
]
DETAIL = ("collision", "collision_last_step", "close_001", "beeps")
"""At the largest crowd: the mean over seeds of these."""


def table(humans: tuple[int, ...], prefix: str, exact: list[Path]) -> None:
    """One placement's rows, paired differences and details at its largest crowd."""
    files = {EXACT: exact}
    files |= {k: sorted(HERE.glob(f"{prefix}{stem}-seed[0-9].json")) for k, stem in RULES.items()}
    runs = {k: [results_by_size(f) for f in v] for k, v in files.items() if len(v) == 3}
    print("| rule | " + " | ".join(f"{n}: success / collision" for n in humans) + " |")
    print("|---|" + "---|" * len(humans))
    for label, seeds in runs.items():
        print(f"| {label} | " + " | ".join(seeds_cell(seeds, n) for n in humans) + " |")
    print("\nSuccess minus the other rule's, paired by training seed:\n")
    print("| rule | against | " + " | ".join(str(n) for n in humans) + " |")
    print("|---|---|" + "---|" * len(humans))
    for a, b in PAIRED:
        if a in runs and b in runs:
            cells = " | ".join(paired_cell(runs[a], runs[b], n) for n in humans)
            print(f"| {a} | {b} | {cells} |")
    n = humans[-1]
    print(f"\nAt {n} humans, the mean over seeds:\n")
    print("| rule | " + " | ".join(DETAIL) + " |")
    print("|---|" + "---:|" * len(DETAIL))
    for label, seeds in runs.items():
        cells = " | ".join(f"{sum(s[n][m] for s in seeds) / len(seeds):.3f}" for m in DETAIL)
        print(f"| {label} | {cells} |")


def main() -> None:
    for k, (name, (humans, prefix, exact)) in enumerate(SETS.items()):
        print(("\n" if k else "") + f"### {name}\n")
        table(humans, prefix, exact)


if __name__ == "__main__":
    main()
