"""Does averaging the seeds' values help? (E12: each seed fails other door cases)

The models MODELS (one variant trained in one world, e.g. the shipped navformer-beep's three
seeds) act as one policy whose V is the mean of theirs (`elevnav.policies.value.ensemble`),
on the test cases (test seed 0, shielded, the default world) of each placement and crowd
size. Compare with each member's own results (experiments/recipe_test.py, seeds.py).

Run: python experiments/ensemble.py [--models A.zip,B.zip,C.zip] [--placements door,uniform]
     [--humans 8] [--episodes 1000] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from placement import test_world

from elevnav.evaluation import evaluate, model_sha256
from elevnav.io import write_text_atomic
from elevnav.models import load_policy
from elevnav.policies.value import ensemble

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = (
    "models/seeds/navformer-beep-seed0.zip",
    "models/navformer-beep.zip",
    "models/seeds/navformer-beep-seed2.zip",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--models", default=",".join(SHIPPED))
    parser.add_argument("--placements", default="door,uniform")
    parser.add_argument("--humans", default="8", help="crowd sizes, comma-separated")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--json", type=Path, default=ROOT / "docs" / "ensemble.json")
    args = parser.parse_args()
    files = [ROOT / m for m in args.models.split(",")]
    loaded = [load_policy(f) for f in files]
    if any(world != loaded[0][1] for _, world in loaded):
        raise SystemExit(f"--models {args.models}: the models were trained in different worlds")
    policy = ensemble([p for p, _ in loaded])
    sizes = [int(n) for n in args.humans.split(",")]
    rows = []
    for placement in args.placements.split(","):
        cfg = test_world(placement)
        for r in evaluate(policy, cfg, sizes, args.episodes, 0, progress=False):
            rows.append({"placement": placement, **r.__dict__})
            print(
                f"{placement}, {r.humans} humans: success {r.success:.3f}, collision "
                f"{r.collision:.3f}, beeps {r.beeps:.2f}, time {r.time:.2f} s",
                flush=True,
            )
    doc = {
        "models": [
            {"model": m, "model_sha256": model_sha256(f)}
            for m, f in zip(args.models.split(","), files)
        ],
        "episodes": args.episodes,
        "test_seed": 0,
        "shield": True,
        "rows": rows,
    }
    write_text_atomic(args.json, json.dumps(doc, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
