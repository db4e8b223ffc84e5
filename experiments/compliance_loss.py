"""Where the loss lies when each person heeds a beep with probability 0.5: cases with no way in
past the people who ignore it, or cases with one that the robot does not take? (issue "The
robot decides from what it can observe", its held-out crowd `compliance-0.5`)

For each development case (test seed 0) of a shipped `-searched` file's world with
`compliance = 0.5` (the metric world at 4 people, the paper world at 8), the people who will
ignore every beep are drawn as the simulator draws them (`World.initial_state`). A case is
*shut* when no collision-free way leads the robot in past those people standing where they
start (`elevnav.world.reach.way_blocked`), the people who heed a beep counted as gone. No beep
moves the others and they mean to stay where they stand, but ORCA still moves them aside for
people walking past (reciprocal avoidance), so a shut case is not proof that no robot gets
in: the script runs the file on the same cases (its own rule, in process: the same per-case
outcomes as `elevnav evaluate`'s Navigator path), every step recorded, and prints how far
those people moved, the file's success in shut and in open cases, and in the open cases it
fails how often it beeped and where it ended (the gap to the nearest person who ignores the
beep, how far past the door line (y, metres into the cabin), and whether a way in was open
from where it stood past everyone where they stood: at the time limit, at some step, and in
what share of its steps).

Run: python experiments/compliance_loss.py [--world metric|paper] [--cases 1000] [--seed 0]
     [--json docs/experiments/e32/compliance-loss-WORLD.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from elevnav.config import override
from elevnav.evaluation import run_test_cases
from elevnav.evaluation.cases import case_indices
from elevnav.io import write_text_atomic
from elevnav.models import load_policy
from elevnav.rollout import episode_rng, episode_scenario
from elevnav.stats import wilson
from elevnav.world.config import units_per_metre
from elevnav.world.dynamics import World
from elevnav.world.reach import way_blocked, ways_blocked

ROOT = Path(__file__).resolve().parents[1]
WORLDS = {
    "metric": ("models/metric/navformer-beep-searched.zip", 4),
    "paper": ("models/navformer-beep-searched.zip", 8),
}
"""world -> (model file, people)."""


def shut_cases(world: World, humans: int, cases: int, seed: int) -> tuple[np.ndarray, list]:
    """(cases,) whether each test case's way in is shut by the people who ignore beeps, and
    each case's (n,) mask of those people."""
    shut, ignore = [], []
    for index in case_indices(humans, cases):
        scenario = episode_scenario(seed, "test", index, world.cfg, humans)
        state = world.initial_state([scenario], humans, [episode_rng(seed, "test", index)])
        ignores = ~state.complies[0, :humans]
        ignore.append(ignores)
        shut.append(way_blocked(world.cfg, scenario.humans[ignores], scenario.robot))
    return np.array(shut), ignore


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--world", choices=list(WORLDS), default="metric")
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    model, humans = WORLDS[args.world]
    policy, own = load_policy(ROOT / model)
    cfg = override(own, ["compliance=0.5"])
    world = World(cfg)
    shut, ignore = shut_cases(world, humans, args.cases, args.seed)
    episodes = run_test_cases(policy, cfg, humans, args.cases, args.seed, record=True)
    success = np.array([ep.event == "success" for ep in episodes])
    metre = units_per_metre(cfg)
    moved = np.array(
        [
            np.linalg.norm(
                np.array(ep.positions)[:, 1:][:, ig] - ep.scenario.humans[ig], axis=2
            ).max(initial=0.0)
            / metre
            for ep, ig in zip(episodes, ignore)
        ]
    )
    open_ = ~shut
    failed = open_ & ~success
    beeps = np.array([ep.beeps for ep in episodes])
    radii = cfg.robot_radius + cfg.human_radius
    ends = [np.asarray(ep.positions[-1]) for ep in episodes]
    end_gap = np.array(
        [
            (np.linalg.norm(end[1:][ig] - end[0], axis=1) - radii).min(initial=np.inf) / metre
            for end, ig in zip(ends, ignore)
        ]
    )
    end_y = np.array([end[0][1] / metre for end in ends])

    def way_open(ep) -> np.ndarray:
        """(T,) whether at each recorded step a way in was open from where the robot stood,
        past everyone where they stood."""
        pos = np.array(ep.positions)
        everyone = np.ones((len(pos), pos.shape[1] - 1), bool)
        return ~ways_blocked(cfg, pos[:, 1:], everyone, pos[:, 0])

    opens = [way_open(ep) for ep, f in zip(episodes, failed) if f]

    def mean(values) -> float | None:
        """The mean of `values`, None for none."""
        return float(np.mean(values)) if len(values) else None

    def median(values) -> float | None:
        """The median of `values`, None for none."""
        return float(np.median(values)) if len(values) else None

    out = {
        "model": model,
        "humans": humans,
        "cases": args.cases,
        "seed": args.seed,
        "world_set": ["compliance=0.5"],
        "ignorers_per_case": float(np.mean([ig.sum() for ig in ignore])),
        "shut": float(shut.mean()),
        "open": float(open_.mean()),
        "open_wilson95": wilson(float(open_.mean()), args.cases),
        "success": float(success.mean()),
        "success_in_shut": mean(success[shut]),
        "success_in_open": mean(success[open_]),
        "ignorer_moved_max_m": float(moved.max()),
        "ignorer_moved_p99_m": float(np.quantile(moved, 0.99)),
        "beeps_open_success": mean(beeps[open_ & success]),
        "beeps_open_failed": mean(beeps[failed]),
        "open_failed_end_gap_to_ignorer_median_m": median(end_gap[failed]),
        "open_failed_ignorer_within_10cm": mean(end_gap[failed] <= 0.1),
        "open_failed_way_open_at_end": mean([w[-1] for w in opens]),
        "open_failed_way_open_at_some_step": mean([w.any() for w in opens]),
        "open_failed_way_open_steps": mean([w.mean() for w in opens]),
        "open_failed_end_y_median_m": median(end_y[failed]),
    }
    print(json.dumps(out, indent=2))
    path = Path(
        args.json or ROOT / "docs" / "experiments" / "e32" / f"compliance-loss-{args.world}.json"
    )
    write_text_atomic(path, json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
