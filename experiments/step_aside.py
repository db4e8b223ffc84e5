"""How long a beeped human takes to clear the robot's corridor (issue: humans that creep).

The robot stands at (0, -1.5 r_i) on the landing and beeps once; one human stands straight
ahead at (x0, 2 r_i) (x0 = 0: dead ahead; others, up to 1.5 r_i: partly in the corridor; r_i
the human radius, 1 in the paper's world). We step the world with the robot staying and
report how far the human has moved sideways and when its body has left the corridor
|x| < r_i + r (cleared) and when it reached its new goal (within 0.05).

Run: python experiments/step_aside.py [--preset metric] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse

from elevnav.bench.world import step_aside_times as clear_time
from elevnav.config import override
from elevnav.world.config import preset
from elevnav.world.dynamics import World


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--preset", default="paper", help="the world preset: paper or metric")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    cfg = override(preset(args.preset), args.set)
    world = World(cfg)
    reach = cfg.human_radius + cfg.robot_radius
    print(
        f"corridor half-width r_i + r = {reach}; the least time at v_max "
        f"{cfg.human_max_speed}: {reach / cfg.human_max_speed:.2f} s from dead ahead"
    )
    print(
        "| human starts at x | cleared the corridor (s) | reached its goal (s) | "
        "|x| after 0.5 / 1 / 2 s |\n|---:|---:|---:|---|"
    )
    for x0 in (f * cfg.human_radius for f in (0.0, 0.5, 1.0, 1.5)):
        cleared, arrived, xs = clear_time(world, x0)
        at = [xs[int(t / cfg.time_step) - 1] for t in (0.5, 1.0, 2.0)]
        print(
            f"| {x0} | {cleared if cleared is not None else 'never'} | "
            f"{arrived if arrived is not None else 'never'} | "
            f"{' / '.join(f'{v:.2f}' for v in at)} |"
        )


if __name__ == "__main__":
    main()
