"""Beeps where the way is free against where it is blocked (issue: the beep used out of habit).

Random scenes (seed 0, uniform placement) with 5-8 humans are sorted by whether the way in is
blocked while nobody moves (`elevnav.world.reach.door_blocked`, SPEC.md section 1). Every
beeping policy runs the first CASES free scenes and the first CASES blocked ones of each crowd
size; the table gives beeps per episode and success on each. A policy that beeps only when it
must beeps near zero times on the free scenes. Writes docs/free-door-beeps.json.

Run: python experiments/free_door_beeps.py [--cases 200] [--no-shield] [--humans 7,8]
     [--policies orca-beep,models/navformer-beep.zip] [--set placement=door ...] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from elevnav.config import override, to_dict
from elevnav.evaluation import evaluate, model_sha256
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline
from elevnav.world.config import preset
from elevnav.world.reach import door_blocked
from elevnav.world.scenarios import random_scenario

ROOT = Path(__file__).resolve().parents[1]
POLICIES = ("orca-beep", "models/sarl-beep.zip", "models/navformer-beep.zip")


def split_cases(cfg, humans: int, cases: int, seed: int = 0) -> dict[str, list]:
    """The first `cases` free and blocked random scenes of `humans` humans."""
    rng = np.random.default_rng([seed, humans])
    out: dict[str, list] = {"free": [], "blocked": []}
    while min(len(v) for v in out.values()) < cases:
        sc = random_scenario(cfg, humans, rng)
        kind = "blocked" if door_blocked(cfg, sc) else "free"
        if len(out[kind]) < cases:
            out[kind].append(sc)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--no-shield", action="store_true")
    parser.add_argument("--json", default=str(ROOT / "docs" / "free-door-beeps.json"))
    parser.add_argument("--humans", default="5,6,7,8", help="crowd sizes, comma-separated")
    parser.add_argument("--policies", default=",".join(POLICIES), help="comma-separated")
    parser.add_argument(
        "--set", action="append", default=[], help="a world field, e.g. placement=door"
    )
    args = parser.parse_args()
    cfg = override(preset("paper"), args.set)
    sizes = [int(n) for n in args.humans.split(",")]
    split = {n: split_cases(cfg, n, args.cases) for n in sizes}
    rows = []
    print(
        f"{args.cases} free and {args.cases} blocked scenes per crowd size (seed 0; "
        f"{cfg.placement} placement{''.join(', ' + s for s in args.set)})"
    )
    print("| policy | humans | beeps, free | success, free | beeps, blocked | success, blocked |")
    print("|---|---:|---:|---:|---:|---:|")
    for name in args.policies.split(","):
        path = str(ROOT / name) if name.endswith(".zip") else name
        policy, _, label = load_policy_or_baseline(path, cfg, shield=not args.no_shield)
        model = {"model": name, "model_sha256": model_sha256(path)}
        for n in sizes:
            got = {
                kind: evaluate(policy, cfg, [n], 0, 0, scenarios=scs, progress=False)[0]
                for kind, scs in split[n].items()
            }
            rows.append(
                {"policy": label, "humans": n}
                | model
                | {
                    f"{k}_{kind}": getattr(r, k)
                    for kind, r in got.items()
                    for k in ("beeps", "success", "collision")
                }
            )
            print(
                f"| {name} | {n} | {got['free'].beeps:.2f} | {got['free'].success:.3f} | "
                f"{got['blocked'].beeps:.2f} | {got['blocked'].success:.3f} |"
            )
    out = {
        "cases": args.cases,
        "seed": 0,
        "shield": not args.no_shield,
        "overrides": args.set,
        "world": to_dict(cfg),
        "rows": rows,
    }
    write_text_atomic(Path(args.json), json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
