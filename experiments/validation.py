"""Every baseline and shipped model on the training runs' validation cases: the first 500
cases of the `validation` seed range with 8 humans, seed 0 (the cases a training run
validates on; the shipped models chose their best checkpoint on the first 100). Writes
docs/validation.json (each row with the world it ran in and the model file's SHA-256) and
prints a table.

Run: python experiments/validation.py [--episodes 500]    (about 3 minutes here)
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path

from elevnav.config import to_dict
from elevnav.evaluation import model_sha256, run_validation_cases, summarize
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline

ROOT = Path(__file__).resolve().parents[1]
POLICIES = [
    "orca",
    "orca-beep",
    *(f"models/{v}.zip" for v in ("sarl", "sarl-beep", "navformer", "navformer-beep")),
    *(f"models/full/{v}.zip" for v in ("sarl", "sarl-beep", "navformer", "navformer-beep")),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--humans", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=str(ROOT / "docs" / "validation.json"))
    args = parser.parse_args()
    rows = {}
    print(f"{args.episodes} validation cases, {args.humans} humans, seed {args.seed}")
    print("| policy | success | collision | timeout | reward |\n|---|---:|---:|---:|---:|")
    for name in POLICIES:
        path = str(ROOT / name) if name.endswith(".zip") else name
        policy, cfg, _ = load_policy_or_baseline(path)
        eps = run_validation_cases(policy, cfg, args.humans, args.episodes, args.seed)
        r = summarize(args.humans, eps, cfg)
        rows[name] = asdict(r) | {"world": to_dict(cfg), "model_sha256": model_sha256(path)}
        print(
            f"| {name} | {r.success:.3f} | {r.collision:.3f} | {r.timeout:.3f} | {r.reward:.3f} |",
            flush=True,
        )
    write_text_atomic(
        Path(args.json),
        json.dumps(
            {"episodes": args.episodes, "humans": args.humans, "seed": args.seed, "results": rows},
            indent=2,
        )
        + "\n",
    )
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
