"""Does a model's value network overestimate where it starts? (issue 9, step 3)

For each model: the validation cases (8 humans, seed 0, shielded) run greedily; per case
V(s0), the network's value of the first state, against the discounted return the episode
got. Also how often the robot stood still (a step that moved it less than 1e-6) and how the
episodes ended. A timid policy that the memory never shows what hanging back costs should
overrate V(s0) and stand more.

Run: python experiments/value_bias.py [MODEL.zip ...] [--cases 500] [--json OUT]
(no MODEL: the shipped models, models/*.zip and models/full/*.zip)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from elevnav.io import write_text_atomic
from elevnav.models import load_policy
from elevnav.rollout import Episode, run_episodes
from elevnav.stats import mean_ci95
from elevnav.world.dynamics import World

ROOT = Path(__file__).resolve().parents[1]


def _label(path: str | Path) -> str:
    """`path` from the repository's root when it lies inside it."""
    full = Path(path).resolve()
    return str(full.relative_to(ROOT) if full.is_relative_to(ROOT) else full)


def value_bias(path: str | Path, cases: int, humans: int = 8, seed: int = 0) -> dict:
    """V(s0) against the return got, standing and outcomes of one model on `cases` cases."""
    policy, cfg = load_policy(path)
    world = World(cfg)
    eps: list[Episode] = run_episodes(
        world, policy, range(cases), seed, "validation", (humans, humans), humans, 32, record=True
    )
    with torch.no_grad():
        value, _ = policy.net(
            torch.from_numpy(np.stack([e.robot[0] for e in eps])),
            torch.from_numpy(np.stack([e.humans[0] for e in eps])),
            torch.from_numpy(np.stack([e.mask[0] for e in eps])),
        )
    v0 = value.numpy()[:, 0].astype(np.float64)
    got = np.array([e.discounted_return(cfg.discount) for e in eps])
    moves = [np.linalg.norm(np.diff(np.array(e.positions)[:, 0], axis=0), axis=1) for e in eps]
    stood = float(np.mean(np.concatenate(moves) < 1e-6))
    events = [e.event for e in eps]
    bias, ci = mean_ci95(list(v0 - got))
    return {
        "model": _label(path),
        "cases": cases,
        "v0": float(v0.mean()),
        "return": float(got.mean()),
        "bias": bias,
        "bias_ci95": ci,
        "stood": stood,
        **{k: events.count(k) / cases for k in ("success", "collision", "timeout")},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("models", nargs="*")
    parser.add_argument("--cases", type=int, default=500)
    parser.add_argument("--json", help="also write the rows here")
    args = parser.parse_args()
    models = args.models or sorted(map(str, ROOT.glob("models/*.zip"))) + sorted(
        map(str, ROOT.glob("models/full/*.zip"))
    )
    rows = []
    print("| model | success | timeout | V(s0) | return | V(s0) - return [95 %] | stood |")
    print("|---|---:|---:|---:|---:|---|---:|")
    for path in models:
        r = value_bias(path, args.cases)
        rows.append(r)
        lo, hi = r["bias_ci95"]
        print(
            f"| {r['model']} | {r['success']:.3f} | {r['timeout']:.3f} | {r['v0']:.2f} | "
            f"{r['return']:.2f} | {r['bias']:+.2f} [{lo:+.2f}, {hi:+.2f}] | {r['stood']:.3f} |",
            flush=True,
        )
    if args.json:
        write_text_atomic(
            Path(args.json), json.dumps({"cases": args.cases, "rows": rows}, indent=1) + "\n"
        )


if __name__ == "__main__":
    main()
