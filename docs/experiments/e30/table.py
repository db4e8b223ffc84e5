"""E30's table: the shipped -searched files with the shield holding its margin (`run.sh`)
against their own rule (the margin dropped where no action keeps it), in the nominal crowd
and as seen through noise and the lidar.

Then issue 32's held-out crowds at a 5 cm margin held, with and without E29's social-force
candidate crowd. One model per world (metric at 4 people, paper world at 8), the development
cases (test seed 0, 1000); each cell: success [95 % Wilson interval over cases] / collision /
timeout; a run not yet made is left out. Margins are in the world's units (the paper
world's are 4 to the metre).

Run: python docs/experiments/e30/table.py
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("e29_table", HERE.parent / "e29" / "table.py")
assert _spec is not None and _spec.loader is not None
E29 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(E29)
"""E29's table script: its cells and its list of issue 32's held-out crowds."""
E27 = HERE.parent / "e27"
WORLDS = {
    "metric": (4, "0.01", ("0.05", "0.10", "0.15")),
    "paper": (8, "0.05", ("0.2", "0.4", "0.6")),
}
"""world -> (people, the file's own margin, the wider ones tried)."""
CONDITIONS = ("nominal", "noisy-tracked", "lidar")
OWN_RULE = {
    ("metric", "nominal"): E27 / "metric-search-margin.json",
    ("metric", "noisy-tracked"): E27 / "heldout-metric-noisy-tracked.json",
    ("paper", "nominal"): E27 / "search-margin-seed1.json",
}
"""Runs of a file's own rule that E27 made (the others are run.sh's `soft` runs)."""


def cell(path: Path, humans: int) -> str:
    """success [interval] / collision / timeout of `path`'s row for `humans` ('-': not run)."""
    return E29.cell(path, humans, "timeout")


def heldout(world: str, humans: int, margin: str) -> None:
    """The held-out crowds: the file's rule (E27), with E29's candidate crowd, with the margin
    held, and both; only conditions whose held run with the candidate was made."""
    print(f"\n{world} world, {humans} people, held-out crowds, margin {margin}:\n")
    print(
        f"| condition | the file's rule | + candidate (E29) | {margin} held "
        f"| {margin} held + candidate |"
    )
    print("|---|---|---|---|---|")
    for condition in E29.CONDITIONS:  # those run here with the candidate
        both = HERE / f"{world}-{condition}-{margin}-hold-candidate.json"
        if not both.exists():
            continue
        own = OWN_RULE.get((world, condition), E27 / f"heldout-{world}-{condition}.json")
        if condition == "noisy-tracked" and not own.exists():
            own = HERE / f"{world}-{condition}-{WORLDS[world][1]}-soft.json"
        cells = [
            cell(own, humans),
            cell(HERE.parent / "e29" / f"{world}-{condition}.json", humans),
            cell(HERE / f"{world}-{condition}-{margin}-hold.json", humans),
            cell(both, humans),
        ]
        print(f"| {condition} | " + " | ".join(cells) + " |")


def main() -> None:
    for world, (humans, own, wider) in WORLDS.items():
        print(f"\n{world} world, {humans} people, margin:\n")
        print(
            f"| condition | {own}, the file's rule | {own}, held | "
            + " | ".join(f"{m}, held" for m in wider)
            + " |"
        )
        print("|---" * (3 + len(wider)) + "|")
        for condition in CONDITIONS:
            soft = OWN_RULE.get((world, condition), HERE / f"{world}-{condition}-{own}-soft.json")
            held = [HERE / f"{world}-{condition}-{m}-hold.json" for m in (own, *wider)]
            cells = [cell(soft, humans), *(cell(p, humans) for p in held)]
            print(f"| {condition} | " + " | ".join(cells) + " |")
        extra = HERE / f"{world}-noisy-tracked-{wider[-1]}-soft.json"
        if extra.exists():
            print(f"\n(noisy-tracked, {wider[-1]}, the file's shield: {cell(extra, humans)})")
    for world, margin in (("metric", "0.05"), ("paper", "0.2")):
        heldout(world, WORLDS[world][0], margin)


if __name__ == "__main__":
    main()
