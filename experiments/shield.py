"""The safety shield on the shipped models: collisions by cause with and without it.

Every shipped model in models/ on the first N test cases per crowd size (seed 0), once as the
paper's unshielded policy and once shielded (the default). Writes docs/shield.json and prints
a table.

Run: python experiments/shield.py [--episodes 500] [--humans 5 6 7 8]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path

from elevnav.evaluation import evaluate
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline

ROOT = Path(__file__).resolve().parents[1]
MODELS = [f"models/{v}.zip" for v in ("sarl", "sarl-beep", "navformer", "navformer-beep")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--humans", type=int, nargs="+", default=[5, 6, 7, 8])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=str(ROOT / "docs" / "shield.json"))
    args = parser.parse_args()
    rows = []
    print(f"{args.episodes} test cases per crowd size, seed {args.seed}")
    print(
        "| model | shield | humans | success | collision | at last step | wall | robot drove "
        "in | human walked in | timeout |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"
    )
    for name in MODELS:
        for shield in (False, True):
            policy, cfg, _ = load_policy_or_baseline(str(ROOT / name), shield=shield)
            for r in evaluate(policy, cfg, args.humans, args.episodes, args.seed, progress=False):
                rows.append({"model": name, "shield": shield, **asdict(r)})
                print(
                    f"| {name} | {'on' if shield else 'off'} | {r.humans} | {r.success:.3f} "
                    f"| {r.collision:.3f} | {r.collision_last_step:.3f} | "
                    f"{r.collision_wall:.3f} | {r.collision_robot:.3f} | "
                    f"{r.collision_human:.3f} | {r.timeout:.3f} |",
                    flush=True,
                )
    write_text_atomic(
        Path(args.json),
        json.dumps({"episodes": args.episodes, "seed": args.seed, "results": rows}, indent=2)
        + "\n",
    )
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
