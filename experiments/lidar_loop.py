"""What seeing through a lidar costs the shipped beep models, and where the cost comes from.

Each shipped beep model (the metric world at 4 people, the paper world at 8) decides through
a Navigator (observed lookahead, door at the identity pose) on CASES test cases of seed 0
(development), four ways, the same cases each:

- `truth`: the simulator's people (elevnav.robot.sim.robot_inputs), no sensing at all;
- `tracked truth`: every person's true centre and radius as a detection, through the tracker
  (what tracking alone costs: confirmation delay, velocity lag);
- `lidar, forest everywhere`: the simulated lidar and the shipped detector with its forest
  judging every cluster, those inside the known cabin too;
- `lidar` (`elevnav evaluate --sense lidar`): the shipped detector as a robot runs it, every
  leg-sized cluster inside the known cabin a leg.

Prints success / collision / timeout per way with 95 % intervals (Wilson), and first the
detector's share of simulated people found (`scoring.simulated_recall`, SCENES validation
scenes, the robot at its start: seed 0, on which `pair_dist` was chosen, and seed 1, on which
nothing was), and the forest everywhere; writes docs/lidar-loop.json.

`--pair-dists 0.45,0.40,0.35` instead compares the detector's `pair_dist` on simulated people
(docs/lidar-pairing.json): how the shipped value was chosen.

Run: python experiments/lidar_loop.py [--cases 300 | --pair-dists D,D,...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from elevnav.bench import cpu_model
from elevnav.evaluation import run_test_cases, summarize
from elevnav.io import write_text_atomic
from elevnav.perception.detector import PeopleDetector, detector_preset
from elevnav.perception.scoring import simulated_recall
from elevnav.perception.tracker import PeopleTracker, scan_tracker
from elevnav.robot import Navigator
from elevnav.robot.senses import LidarSenses, NoisySenses
from elevnav.robot.sim import NavigatorPolicy
from elevnav.stats import wilson
from elevnav.world.config import units_per_metre
from elevnav.world.lidar import sensor_scale

ROOT = Path(__file__).resolve().parents[1]
MODELS = {
    "metric/navformer-beep": ("models/metric/navformer-beep.zip", 4),
    "navformer-beep": ("models/navformer-beep.zip", 8),
}


SCENES = 200


def ways(nav: Navigator) -> dict[str, LidarSenses | NoisySenses | None]:
    scale = sensor_scale(nav.cfg)
    return {
        "truth": None,
        # The lidar's tracker fed every person's true centre and radius (no lidar, no detector).
        "tracked truth": NoisySenses(
            nav.cfg, nav.door, sigma=0.0, tracker=PeopleTracker(scan_tracker(scale))
        ),
        "lidar, forest everywhere": LidarSenses(nav.cfg, nav.door, trust_cabin=False),
        "lidar": LidarSenses(nav.cfg, nav.door),
    }


def pairing(dists: list[float]) -> None:
    """The shipped detector with each `pair_dist` (metres, scaled to each world's units) on
    SCENES validation scenes of seed 0: simulated people found; writes
    docs/lidar-pairing.json."""
    out: dict = {
        "scenes": SCENES,
        "seed": 0,
        "command": f"python experiments/lidar_loop.py --pair-dists {','.join(map(str, dists))}",
    }
    for name, (model, n) in MODELS.items():
        cfg = Navigator.load(ROOT / model).cfg
        scale = sensor_scale(cfg)
        out[name] = {}
        for d in dists:
            det = PeopleDetector(detector_preset(scale, pair_dist=d * units_per_metre(cfg)))
            r = simulated_recall(det, cfg, n, SCENES)
            out[name][str(d)] = r
            print(f"{name} @ {n}, pair_dist {d} m: {r}", flush=True)
    write_text_atomic(ROOT / "docs/lidar-pairing.json", json.dumps(out, indent=1) + "\n")
    print("wrote docs/lidar-pairing.json")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=300)
    ap.add_argument("--pair-dists", help="only compare these pair_dist values (m), comma-separated")
    args = ap.parse_args()
    if args.pair_dists:
        pairing([float(d) for d in args.pair_dists.split(",")])
        return
    out: dict = {
        "cpu": cpu_model(),
        "cases": args.cases,
        "seed": 0,
        "command": f"python experiments/lidar_loop.py --cases {args.cases}",
    }
    for name, (model, n) in MODELS.items():
        nav = Navigator.load(ROOT / model)
        out[name] = {"humans": n}
        det = PeopleDetector(detector_preset(sensor_scale(nav.cfg)))
        for seed, trust in ((0, True), (1, True), (0, False)):
            key = f"simulated people, seed {seed}" + ("" if trust else ", forest everywhere")
            r = simulated_recall(det, nav.cfg, n, SCENES, seed=seed, trust_cabin=trust)
            out[name][key] = r | {"scenes": SCENES}
            print(f"{name} @ {n}, {key}: {r}", flush=True)
        for way, senses in ways(nav).items():
            policy = NavigatorPolicy(nav, senses)
            eps = run_test_cases(policy, nav.cfg, n, args.cases, 0, num_envs=1)
            r = summarize(n, eps, nav.cfg)
            row = {"success": r.success, "collision": r.collision, "timeout": r.timeout}
            out[name][way] = row | {
                "success_ci95": wilson(r.success, args.cases),
                "collision_ci95": wilson(r.collision, args.cases),
            }
            lo, hi = out[name][way]["success_ci95"]
            print(
                f"{name} @ {n}, {way}: success {r.success:.3f} [{lo:.3f}, {hi:.3f}], "
                f"collision {r.collision:.3f}, timeout {r.timeout:.3f}",
                flush=True,
            )
    write_text_atomic(ROOT / "docs/lidar-loop.json", json.dumps(out, indent=1) + "\n")
    print("wrote docs/lidar-loop.json")


if __name__ == "__main__":
    main()
