"""E26's table: the like-for-like paper block, then our changes to navformer-beep one at a time.

Every row is on the development cases (test seed 0, 1000 per size, 6-8 people, uniform), one
step ahead with the exact lookahead, each model in the world it was trained in: the JSON files
written by eval.sh beside this script, and E25's base arm (E10's seeds) for the last rows. A
cell is the mean over the row's training seeds with its 95 % interval (Student's t; one seed:
its figure) of success, then the mean collision rate. The paper's rows are its Tables I and II.

Run: python docs/experiments/e26/table.py
"""

from __future__ import annotations

from pathlib import Path

from elevnav.evaluation.paper import PAPER, PAPER_COLUMNS, PAPER_HUMANS
from elevnav.evaluation.report import paired_cell, results_by_size, seeds_cell

HERE = Path(__file__).resolve().parent
E25 = HERE.parent / "e25"
LIKE = "the paper's crowd, unshielded, one step ahead; 10 SGD batches, the paper's exploration"
ROWS: list[tuple[str, str, list[Path]]] = [
    ("ORCA", "deterministic", [HERE / "orca.json"]),
    ("SARL", f"E5, 3 seeds: {LIKE}", sorted(HERE.glob("sarl-seed*.json"))),
    ("SARL, full schedule", "100 SGD batches, one seed", [HERE / "full-sarl.json"]),
    ("NavFormer", f"E5, 3 seeds: {LIKE}", sorted(HERE.glob("navformer-seed*.json"))),
    ("NavFormer, full schedule", "100 SGD batches, one seed", [HERE / "full-navformer.json"]),
    ("SARL (w/ beep)", f"E8's control, 3 seeds: {LIKE}", sorted(HERE.glob("paper-sarl-*.json"))),
    ("SARL (w/ beep), full schedule", "100 SGD batches, one seed", [HERE / "full-sarl-beep.json"]),
    (
        "NavFormer (w/ beep)",
        f"E8's control, 3 seeds: {LIKE}",
        sorted(HERE.glob("paper-navformer-*.json")),
    ),
    (
        "NavFormer (w/ beep), full schedule",
        "100 SGD batches, one seed",
        [HERE / "full-navformer-beep.json"],
    ),
    (
        "+ people step aside",
        "E8, 3 seeds: trained and tested with beeped people leaving in 2 s, not 5.75",
        sorted(HERE.glob("yield-navformer-*.json")),
    ),
    (
        "+ epsilon 0.1 throughout",
        "E10, 3 seeds (E25's base arm), still unshielded",
        sorted(E25.glob("base-seed*.noshield.json")),
    ),
    ("+ the shield", "the same 3 seeds, shielded", sorted(E25.glob("base-seed*.shield.json"))),
    (
        "+ the best seed by validation",
        "the shipped file (seed 1), shielded",
        [E25 / "base-seed1.shield.json"],
    ),
]

PAIRED = {
    "+ people step aside": "NavFormer (w/ beep)",
    "+ epsilon 0.1 throughout": "+ people step aside",
    "+ the shield": "+ epsilon 0.1 throughout",
}
"""A change's row -> the row it is paired with by training seed (each sorted seed 0, 1, 2)."""


def main() -> None:
    got: dict[str, list[dict[int, dict]]] = {}
    sizes = " | ".join(f"{n}: success / collision" for n in PAPER_HUMANS)
    print(f"| row | what differs | seeds | {sizes} |")
    print("|---|---|---:|" + "---|" * len(PAPER_HUMANS))
    for label, differs, files in ROWS:
        paper = PAPER.get(label)
        if paper is not None:
            s, c = PAPER_COLUMNS["success"], PAPER_COLUMNS["collision"]
            cells = " | ".join(f"{row[s]:.2f} / {row[c]:.2f}" for row in paper)
            print(f"| *paper: {label}* | the paper's Tables I and II | - | {cells} |")
        missing = [f.name for f in files if not f.exists()]
        if missing or not files:
            print(f"| {label} | {differs} | - | not evaluated yet: {missing or 'no files'} |")
            continue
        runs = got[label] = [results_by_size(f) for f in files]
        cells = " | ".join(seeds_cell(runs, n) for n in PAPER_HUMANS)
        print(f"| {label} | {differs} | {len(runs)} | {cells} |")
    print("\nEach change's success minus the row before it, paired by training seed:\n")
    print("| change | against | " + " | ".join(str(n) for n in PAPER_HUMANS) + " |")
    print("|---|---|" + "---|" * len(PAPER_HUMANS))
    for label, base in PAIRED.items():
        if label in got and base in got:
            cells = " | ".join(paired_cell(got[label], got[base], n) for n in PAPER_HUMANS)
            print(f"| {label} | {base} | {cells} |")


if __name__ == "__main__":
    main()
