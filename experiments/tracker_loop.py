"""Which tracker settings lose least through the simulated lidar: the metric beep model at 4
people (`--world paper`: the paper world's at 8) on CASES development cases (test seed 0;
`--seed 1` for a throwaway look), the shipped detector, one variant of the lidar's tracker
(`scan_tracker`) per run (--set KEY=VALUE of TrackerConfig, repeatable). `--truth` feeds the
tracker every person's true centre and radius instead of the detector's (`lidar_loop.py`'s
"tracked truth"): what tracking alone costs.
Prints success / collision / timeout.

Run: python experiments/tracker_loop.py [--world metric|paper] [--cases 200] [--seed 0] [--truth]
    [--set confirm_hits=2 ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from elevnav.config import override
from elevnav.evaluation import run_test_cases, summarize
from elevnav.perception.tracker import PeopleTracker, scan_tracker
from elevnav.robot import Navigator
from elevnav.robot.senses import LidarSenses, NoisySenses
from elevnav.robot.sim import NavigatorPolicy

ROOT = Path(__file__).resolve().parents[1]
WORLDS = {
    "metric": ("models/metric/navformer-beep.zip", 4),
    "paper": ("models/navformer-beep.zip", 8),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--world", choices=list(WORLDS), default="metric")
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--truth", action="store_true", help="track the true people, no lidar")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    model, n = WORLDS[args.world]
    nav = Navigator.load(ROOT / model)
    tracker = PeopleTracker(override(scan_tracker(args.world), args.set))
    senses = (
        NoisySenses(nav.cfg, nav.door, sigma=0.0, tracker=tracker)
        if args.truth
        else LidarSenses(nav.cfg, nav.door, tracker=tracker)
    )
    eps = run_test_cases(NavigatorPolicy(nav, senses), nav.cfg, n, args.cases, args.seed, 1)
    r = summarize(n, eps, nav.cfg)
    print(
        f"{args.world} at {n}, {args.set or 'preset'}{' (tracked truth)' if args.truth else ''}, "
        f"seed {args.seed}: "
        f"success {r.success:.3f}, collision {r.collision:.3f}, timeout {r.timeout:.3f}"
    )


if __name__ == "__main__":
    main()
