"""How many crowd-by-the-door cases can any policy get through? (issue 9: door, 8 humans)

The target asks 0.90 on the 1000 test cases with the crowd by the door (8 humans, test seed 0,
the default world, shielded). This runs every POLICY on those cases and keeps, per case,
whether it succeeded; a case is *solved* when any one did. The cases none solved are then
searched: RESTARTS runs of each SEARCH model with exploration (a uniformly random allowed
action with probability EPSILON at every step; restart r draws from seed r, so the search is
reproducible), and any success solves the case. The solved fraction bounds from below what a
policy could reach on these cases: a case nothing got through may still have a way. The
unsolved cases are described by whether their door is blocked while nobody moves
(`elevnav.world.reach.door_blocked`). Each policy's own success must equal its test figure
(recipe_test.py, seeds.py), which checks that the cases are the same.

Run: python experiments/door_ceiling.py [--humans 8] [--cases 1000] [--restarts 32]
     [--epsilon 0.25] [--policies orca-beep,FILE,...] [--search FILE,...] [--workers 2]
     [--json docs/door-ceiling.json]
FILE may be a glob (quoted), e.g. 'docs/experiments/e10/*/navformer-beep-seed*.zip'.
"""

from __future__ import annotations

import argparse
import glob
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch
from placement import test_world

from elevnav.config import to_dict
from elevnav.evaluation import case_scenarios, model_sha256, run_test_cases
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline
from elevnav.rollout import run_episodes
from elevnav.world.dynamics import World
from elevnav.world.reach import door_blocked
from elevnav.world.scenarios import Scenario

ROOT = Path(__file__).resolve().parents[1]
POLICIES = (
    "orca-beep",
    "models/navformer-beep.zip",
    "models/seeds/navformer-beep-seed*.zip",
    "models/sarl-beep.zip",
    "models/seeds/sarl-beep-seed*.zip",
    "docs/experiments/e8/navformer-beep-seed*.zip",
    "docs/experiments/e8/sarl-beep-seed*.zip",
    "docs/experiments/e1*/*/*-beep-seed*.zip",
)
SEARCH = ("models/navformer-beep.zip",)


def expand(patterns: str) -> list[str]:
    """Baseline names and model files (globs relative to the repository), in order, once."""
    out: list[str] = []
    for p in patterns.split(","):
        found = [p] if not p.endswith(".zip") else sorted(glob.glob(str(ROOT / p)))
        out += [f for f in found if f not in out]
    return out


def label(name: str) -> str:
    """A policy's name relative to the repository."""
    return str(Path(name).relative_to(ROOT)) if name.startswith(str(ROOT)) else name


def successes(name: str, humans: int, cases: int) -> list[bool]:
    """Per test case (test seed 0, shielded): did `name` succeed."""
    torch.set_num_threads(1)
    cfg = test_world("door")
    policy = load_policy_or_baseline(name, cfg)[0]
    return [e.event == "success" for e in run_test_cases(policy, cfg, humans, cases, 0)]


def search(
    name: str, cases: list[int], scenes: list[Scenario], restarts: int, epsilon: float
) -> list[int]:
    """The cases of `cases` (their scenarios `scenes`) that some of `restarts` exploring runs
    of model `name` get through (restart r explores with the generators of seed r)."""
    torch.set_num_threads(1)
    cfg = test_world("door")
    policy = load_policy_or_baseline(name, cfg)[0]
    policy.epsilon = epsilon  # type: ignore[attr-defined]
    scene = dict(zip(cases, scenes))
    todo, solved = list(cases), []
    for r in range(1, restarts + 1):
        if not todo:
            break
        n_max = max(len(scene[k].humans) for k in todo)
        eps = run_episodes(
            World(cfg), policy, todo, r, "test", (0, 0), n_max, scenarios=[scene[k] for k in todo]
        )
        solved += [k for k, e in zip(todo, eps) if e.event == "success"]
        todo = [k for k in todo if k not in solved]
    return sorted(solved)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--humans", type=int, default=8)
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--restarts", type=int, default=32)
    parser.add_argument("--epsilon", type=float, default=0.25)
    parser.add_argument("--policies", default=",".join(POLICIES))
    parser.add_argument("--search", default=",".join(SEARCH))
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument("--json", type=Path, default=ROOT / "docs" / "door-ceiling.json")
    args = parser.parse_args()
    if not 0 < args.epsilon <= 1:
        raise SystemExit(f"--epsilon {args.epsilon}: must be in (0, 1]")
    policies, searchers = expand(args.policies), expand(args.search)
    if not policies:
        raise SystemExit(f"--policies {args.policies}: no such baseline or model file")
    if not searchers or any(not m.endswith(".zip") for m in searchers):
        raise SystemExit(f"--search {args.search}: only value models (.zip files) can search")
    n, cases = args.humans, args.cases
    cfg = test_world("door")
    scenes = case_scenarios(cfg, n, cases, 0)
    with ProcessPoolExecutor(args.workers) as pool:
        got = dict(
            zip(
                policies,
                pool.map(successes, policies, [n] * len(policies), [cases] * len(policies)),
            )
        )
        solved = np.any(list(got.values()), axis=0)
        unsolved = [k for k in range(cases) if not solved[k]]
        share = [unsolved[i :: len(searchers)] for i in range(len(searchers))]
        found = pool.map(
            search,
            searchers,
            share,
            [[scenes[k] for k in ks] for ks in share],
            [args.restarts] * len(searchers),
            [args.epsilon] * len(searchers),
        )
        by_search = dict(zip(searchers, found))
    left = [k for k in unsolved if not any(k in f for f in by_search.values())]
    blocked = [door_blocked(cfg, scenes[k]) for k in range(cases)]
    doc = {
        "humans": n,
        "cases": cases,
        "test_seed": 0,
        "shield": True,
        "world": to_dict(cfg),
        "policies": [
            {"policy": label(p), "model_sha256": model_sha256(p), "success": float(np.mean(s))}
            for p, s in got.items()
        ],
        "solved_by_a_policy": float(np.mean(solved)),
        "search": {
            "models": [label(m) for m in searchers],
            "restarts": args.restarts,
            "epsilon": args.epsilon,
            "solved": sum(len(f) for f in by_search.values()),
        },
        "solved": 1 - len(left) / cases,
        "unsolved_cases": left,
        "blocked": {
            "all": float(np.mean(blocked)),
            "unsolved": float(np.mean([blocked[k] for k in left])) if left else None,
        },
    }
    write_text_atomic(args.json, json.dumps(doc, indent=2) + "\n")
    print(markdown(doc))
    print(f"wrote {args.json}")


def markdown(doc: dict) -> str:
    """The policies' success and what any of them, then the search, solved."""
    lines = [
        f"{doc['cases']} test cases, crowd by the door, {doc['humans']} humans (test seed 0, "
        "shielded, the default world):",
        "",
        "| policy | success |",
        "|---|---:|",
        *(f"| {r['policy']} | {r['success']:.3f} |" for r in doc["policies"]),
        f"| any of them | {doc['solved_by_a_policy']:.3f} |",
        f"| any of them, or {doc['search']['restarts']} exploring runs (epsilon "
        f"{doc['search']['epsilon']}) of {', '.join(doc['search']['models'])} | "
        f"{doc['solved']:.3f} |",
        "",
        f"Door blocked while nobody moves: {doc['blocked']['all']:.3f} of all cases, "
        + (
            f"{doc['blocked']['unsolved']:.3f} of the {len(doc['unsolved_cases'])} unsolved."
            if doc["unsolved_cases"]
            else "no case left unsolved."
        ),
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
