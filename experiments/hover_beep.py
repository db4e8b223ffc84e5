"""Does the learned policy fail at the door because it does not beep there? (E3's follow-up)

The shipped navformer-beep's failures end with the robot at the threshold, most of them
without a single beep. This runs the model as it is and the same model with one rule added:
when the robot stands within `--near` of the door line (outside or just inside) and its last
step was slower than half its preferred speed, after step 8, it beeps while taking the move it
chose (the beep bypasses the shield, which checked the move without it). If the rule lifts
success, a beep there would have opened the way and the value network underrates it; if not,
the beep does not clear the way in time.

Scenes: the first CASES free and blocked ones (experiments/free_door_beeps.py) per placement,
8 humans, seed 0, shielded, in the paper preset's world (with any --set overrides; each row
on its own placement). Writes the rows and that whole world to --json.

Run: python experiments/hover_beep.py [--cases 200] [--model models/navformer-beep.zip]
     [--set KEY=VALUE ...] [--json OUT]
E3's analysis (docs/experiments.md), in the paper's crowd with the model then shipped:
  python experiments/hover_beep.py --model docs/experiments/e8/paper/navformer-beep-seed0.zip \
      --set yield_time_horizon_obst=null --json docs/experiments/e3/hover-beep.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from free_door_beeps import split_cases

from elevnav.config import override, to_dict
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline
from elevnav.policies.base import Decision, Policy
from elevnav.rollout import run_episodes
from elevnav.world.config import preset
from elevnav.world.dynamics import World, WorldState
from elevnav.world.geometry import N_MOVES

ROOT = Path(__file__).resolve().parents[1]


class HoverBeep:
    """`policy`, plus a beep whenever the robot hovers at the door."""

    def __init__(self, policy: Policy, label: str, near: float):
        self.policy, self.near = policy, near
        self.name = f"{label} + beep when hovering at the door"

    def act(self, world: World, state: WorldState, rngs=None) -> Decision:
        d = self.policy.act(world, state, rngs)
        cfg = world.cfg
        y = state.robot_pos[:, 1]
        slow = np.hypot(*state.robot_vel.T) < 0.5 * cfg.robot_v_pref
        hover = (np.abs(y) < self.near) & slow & (state.step >= 8)
        action = np.where(hover, d.action % N_MOVES + N_MOVES, d.action)
        return Decision(d.velocity, action >= N_MOVES, action)


def anatomy(world: World, policy, scenes: list, near: float) -> dict:
    """Success, beeps and collisions on `scenes`, and the failures: how many, how many never
    beeped ("silent") and how many ended within `near` of the door line."""
    n = len(scenes)
    eps = run_episodes(
        world, policy, range(n), 0, "test", (8, 8), 8, 32, record=True, scenarios=scenes
    )
    fails = [e for e in eps if e.event != "success"]
    return {
        "success": 1 - len(fails) / n,
        "beeps": float(np.mean([e.beeps for e in eps])),
        "collision": sum(e.event == "collision" for e in eps) / n,
        "failures": len(fails),
        "silent_failures": sum(int(e.beeps == 0) for e in fails),
        "failures_at_door": sum(int(abs(e.positions[-1][0, 1]) < near) for e in fails),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--model", default=str(ROOT / "models" / "navformer-beep.zip"))
    parser.add_argument("--near", type=float, default=1.5)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--json", default=str(ROOT / "docs" / "hover-beep.json"))
    args = parser.parse_args()
    rows = []
    print(
        "| policy | placement | scenes | success | beeps | collision | failures | of them silent |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|")
    for placement in ("uniform", "door"):
        cfg = override(preset("paper", placement=placement), args.set)
        split = split_cases(cfg, 8, args.cases)
        model, _, label = load_policy_or_baseline(args.model, cfg)
        model.name = label
        for policy in (model, HoverBeep(model, label, args.near)):
            for kind, scenes in split.items():
                row = {"policy": policy.name, "placement": placement, "scenes": kind}
                row |= anatomy(World(cfg), policy, scenes, args.near)
                rows.append(row)
                print(
                    f"| {policy.name} | {placement} | {kind} | {row['success']:.3f} | "
                    f"{row['beeps']:.2f} | {row['collision']:.3f} | {row['failures']} | "
                    f"{row['silent_failures']} |",
                    flush=True,
                )
    world = to_dict(override(preset("paper"), args.set))  # each row on its own placement
    doc = {"cases": args.cases, "humans": 8, "seed": 0, "near": args.near, "overrides": args.set}
    doc |= {"world": world, "rows": rows}
    write_text_atomic(Path(args.json), json.dumps(doc, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
