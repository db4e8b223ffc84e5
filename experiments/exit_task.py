"""The exit task's baselines (issue "Getting out again"): ORCA and the rule-based beep
(`orca-beep`) getting out of the cabin past the people inside, in the paper world (5-8
people; and with 2 more waiting on the landing in front of the door, `landing_humans = 2`)
and the metric one (1-4; and 3-6 with 2 of them outside), uniform and door placement, CASES
development cases per crowd size (test seed SEED). Prints the tables and writes
docs/exit-baselines.json (with --only, replaces those worlds' rows in it).

Run: python experiments/exit_task.py [--cases 1000] [--seed 0] [--only metric:2 ...]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path

from elevnav.bench import cpu_model
from elevnav.evaluation import evaluate
from elevnav.io import write_text_atomic
from elevnav.world.config import preset

ROOT = Path(__file__).resolve().parents[1]
# (world, people waiting outside): the scenes' sizes (inside and outside together).
WORLDS = {
    ("paper", 0): [5, 6, 7, 8],
    ("paper", 2): [7, 8, 9, 10],
    ("metric", 0): [1, 2, 3, 4],
    ("metric", 2): [3, 4, 5, 6],
}
POLICIES = ("orca", "orca-beep")
PLACEMENTS = ("uniform", "door")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--only",
        action="append",
        choices=[f"{w}:{k}" for w, k in WORLDS],
        help="run only this world:people-outside (repeatable), keeping the other rows",
    )
    args = ap.parse_args()
    path = ROOT / "docs" / "exit-baselines.json"
    only = {(w, int(k)) for w, k in (o.split(":") for o in args.only or [])}
    out: dict = {
        "cpu": cpu_model(),
        "command": f"python experiments/exit_task.py --cases {args.cases} --seed {args.seed}"
        + "".join(f" --only {o}" for o in args.only or []),
        "cases": args.cases,
        "seed": args.seed,
        "rows": [],
    }
    if only:
        old = json.loads(path.read_text())
        if (old["cases"], old["seed"]) != (args.cases, args.seed):
            raise SystemExit(f"{path} holds {old['cases']} cases of seed {old['seed']}")
        out["rows"] = [r for r in old["rows"] if (r["world"], r["landing_humans"]) not in only]
        out["command"] = f"{old['command']}; then {out['command']}"
    for (world, landing), humans in WORLDS.items():
        if only and (world, landing) not in only:
            continue
        for placement in PLACEMENTS:
            extra = {"landing_humans": landing, "crowd": (humans[0], humans[-1])}
            cfg = preset(world, task="exit", placement=placement, **extra)
            outside = f", {landing} waiting outside" if landing else ""
            print(
                f"\n{world} world, exit{outside}, {placement} placement "
                "(success / collision / beeps)"
            )
            print("| policy | " + " | ".join(map(str, humans)) + " |")
            print("|---|" + "---:|" * len(humans))
            for policy in POLICIES:
                rows = evaluate(policy, cfg, humans, args.cases, args.seed, progress=False)
                out["rows"] += [
                    {
                        "world": world,
                        "landing_humans": landing,
                        "placement": placement,
                        "policy": policy,
                        **asdict(r),
                    }
                    for r in rows
                ]
                cells = [f"{r.success:.3f} / {r.collision:.3f} / {r.beeps:.2f}" for r in rows]
                print(f"| {policy} | " + " | ".join(cells) + " |", flush=True)
    write_text_atomic(path, json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
