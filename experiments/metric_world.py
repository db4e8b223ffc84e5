"""What fits the `metric` world (the paper's real 1.5 m x 2.0 m elevator), and how often the
door is blocked at each crowd size.

For n = 1..8 humans and each placement (`uniform`, `door`): whether a crowd can be placed at
all (`random_scenario` gives up after placement_tries per human and 50 restarts), the fraction
of CASES random scenes (seed 0) whose way in is blocked while nobody moves
(`elevnav.world.reach.door_blocked`), and the ORCA and rule-based-beep baselines' success on
the first EPISODES test cases, for the unicycle TurtleBot (the preset) and a holonomic robot of
the same size and speed. The paper's world is given for comparison. Writes
docs/metric-world.json and prints a table.

Run: python experiments/metric_world.py [--cases 1000] [--episodes 500]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from elevnav.evaluation import evaluate
from elevnav.io import write_text_atomic
from elevnav.policies import make_policy
from elevnav.world.config import preset
from elevnav.world.reach import blocked_fraction
from elevnav.world.scenarios import ScenarioError, random_scenario

ROOT = Path(__file__).resolve().parents[1]


def fits(cfg, n: int, tries: int = 20) -> bool:
    """Whether `tries` random crowds of n can be placed (seed 0)."""
    rng = np.random.default_rng(0)
    try:
        for _ in range(tries):
            random_scenario(cfg, n, rng)
    except ScenarioError:
        return False
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--json", default=str(ROOT / "docs" / "metric-world.json"))
    args = parser.parse_args()
    rows = []
    print(f"door blocked: {args.cases} random scenes per cell, seed 0")
    print("| world | placement | humans | fits | door blocked |\n|---|---|---:|---|---:|")
    for world, sizes in (("metric", range(1, 9)), ("paper", range(5, 9))):
        for placement in ("uniform", "door"):
            cfg = preset(world, placement=placement)
            for n in sizes:
                ok = fits(cfg, n)
                blocked = blocked_fraction(cfg, n, args.cases) if ok else None
                rows.append(
                    {
                        "world": world,
                        "placement": placement,
                        "humans": n,
                        "fits": ok,
                        "blocked": blocked,
                    }
                )
                shown = "-" if blocked is None else f"{blocked:.3f}"
                print(f"| {world} | {placement} | {n} | {'yes' if ok else 'no'} | {shown} |")
    baselines = []
    print(f"\nbaselines in the metric world, {args.episodes} test cases per size, seed 0")
    print("| robot | policy | humans | success | collision | timeout | time (s) | beeps |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for kinematics in ("unicycle", "holonomic"):
        cfg = preset("metric", kinematics=kinematics)
        for name in ("orca", "orca-beep"):
            sizes = list(range(cfg.crowd[0], cfg.crowd[1] + 1))
            for r in evaluate(make_policy(name), cfg, sizes, args.episodes, 0, progress=False):
                baselines.append({"kinematics": kinematics, "policy": name, **r.__dict__})
                print(
                    f"| {kinematics} | {name} | {r.humans} | {r.success:.3f} | "
                    f"{r.collision:.3f} | {r.timeout:.3f} | {r.time:.2f} | {r.beeps:.2f} |"
                )
    out = {
        "cases": args.cases,
        "episodes": args.episodes,
        "seed": 0,
        "placement": rows,
        "baselines": baselines,
    }
    write_text_atomic(Path(args.json), json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
