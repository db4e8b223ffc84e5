"""Which tracker settings lose least through the simulated lidar: the metric beep model at 4
people on CASES development cases (test seed 0), the shipped detector, one variant of the lidar's
tracker (`scan_tracker`) per run (--set KEY=VALUE of TrackerConfig, repeatable). Prints
success / collision / timeout.

Run: python benchmarks/tracker_loop.py [--cases 200] [--set confirm_hits=2 ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from elevnav.config import override
from elevnav.evaluation import run_test_cases, summarize
from elevnav.perception.tracker import PeopleTracker, scan_tracker
from elevnav.robot import Navigator
from elevnav.robot.senses import LidarSenses
from elevnav.robot.sim import NavigatorPolicy

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    nav = Navigator.load(ROOT / "models/metric/navformer-beep.zip")
    tracker = PeopleTracker(override(scan_tracker("metric"), args.set))
    policy = NavigatorPolicy(nav, LidarSenses(nav.cfg, nav.door, tracker=tracker))
    n = 4
    eps = run_test_cases(policy, nav.cfg, n, args.cases, 0, num_envs=1)
    r = summarize(n, eps, nav.cfg)
    print(
        f"{args.set or 'preset'}: success {r.success:.3f}, collision {r.collision:.3f}, "
        f"timeout {r.timeout:.3f}"
    )


if __name__ == "__main__":
    main()
