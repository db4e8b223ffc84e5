"""The shipped models deciding as a robot would (issue "The robot decides from what it can
observe"): the lookahead told the simulator's hidden state (`exact`, as trained) against one
that knows only what a robot observes (`observed`, elevnav.policies.crowd_model), with and
without the shield's clearance margin, in the nominal crowd and in held-out conditions the
models were not trained in (simulator `--set`s the robot's model of the world does not know):

- `visible`: people see the robot and make way for it (`robot_visible = true`);
- `compliance-0.5`: each person heeds a beep with probability 0.5;
- `delay-1s`: people respond to a beep 1 s late (a later beep does not restart the wait);
- `social-force`: people move by Helbing and Molnar's social force with its published
  parameters (elevnav.world.social_force) and see the robot as they see each other;
- `door-turn`: each person, with probability 0.5, turns to the door when the robot arrives
  and walks to the door line in front of them (as if to get out; `door_turn = 0.5`);
- `noisy`: the robot sees positions with 0.05 m of noise and velocities from their
  differences (`--sense noisy`; observed rules only: the simulator's lookahead is not noisy);
- `noisy-tracked`: the same noisy positions through the PeopleTracker a robot would run
  (`--sense noisy-tracked`);
- `arc` (unicycle models): the robot drives the arcs of a real differential drive while the
  model predicts CrowdNav's turn-then-drive step (or, `+arc` rules, predicts the arcs too);
- `arc-visible`: both, arcs and people who see the robot (the ir-sim setting of issue 32).

Each row: CASES test cases (test seed SEED) per crowd size, shielded, one step ahead, with
success, collision, timeout, beeps and the share of episodes whose closest approach fell
below 0.01 and 0.05 (cm in the metric world). Margins were chosen on test seed 1 (500 cases
per size, metric world: 0.01 m kept success, 0.02 and 0.05 lost it); the reported figures use
seed 0.

Run: python experiments/robot_conditions.py [--cases 1000] [--seed 0]
     [--json docs/robot-conditions.json]
     python experiments/robot_conditions.py --seeds   # the paper beep model's 3 training seeds
The JSON is rewritten as each row finishes; rows already in it (same model file, condition,
rule, cases and seed) are kept, so an interrupted run resumes.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict
from pathlib import Path

from elevnav.config import override
from elevnav.evaluation import evaluate, model_sha256
from elevnav.evaluation.metrics import metric_ci95
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline

ROOT = Path(__file__).resolve().parents[1]
MODELS = {  # model file -> crowd sizes, margin of the `observed+margin` rule (world units)
    "models/metric/navformer-beep.zip": ([1, 2, 3, 4], 0.01),
    "models/metric/navformer.zip": ([1, 2, 3, 4], 0.01),
    "models/navformer-beep.zip": ([8], 0.05),
    "docs/experiments/e21/metric-navformer-beep-robust.zip": ([1, 2, 3, 4], 0.01),
    "docs/experiments/e21/navformer-beep-robust.zip": ([8], 0.05),
}
CONDITIONS = {
    "nominal": [],
    "visible": ["robot_visible=true"],
    "compliance-0.5": ["compliance=0.5"],
    "delay-1s": ["reaction_delay=1.0"],
    "social-force": ["human_motion=social-force", "robot_visible=true"],
    "door-turn": ["door_turn=0.5"],
    "noisy": [],
    "noisy-tracked": [],
    "arc": ["unicycle_step=arc"],
    "arc-visible": ["unicycle_step=arc", "robot_visible=true"],
}
SENSE = {"noisy": "noisy", "noisy-tracked": "noisy-tracked"}
"""Conditions of what the robot senses, not of the simulator (`evaluate --sense`)."""
SEEDS = {  # a shipped model -> the files of its recipe's other training seeds
    "models/navformer-beep.zip": (
        "models/seeds/navformer-beep-seed0.zip",
        "models/seeds/navformer-beep-seed2.zip",
    ),
    "docs/experiments/e21/metric-navformer-beep-robust.zip": tuple(
        f"docs/experiments/e21/seeds/metric-navformer-beep-robust-seed{k}.zip" for k in (0, 1, 2)
    ),
    "docs/experiments/e21/navformer-beep-robust.zip": tuple(
        f"docs/experiments/e21/seeds/navformer-beep-robust-seed{k}.zip" for k in (0, 1, 2)
    ),
}
"""The seeds run with `--seeds`: the paper beep model's in the nominal crowd under the first
three rules, E21's fine-tuned models' (every seed file that exists; the best is among them
under its own name) in every condition under their own rule (`observed+margin`, written in
their files). The metric models' other seeds are not kept in the repository, so their rows
are one model's."""
RULES = ("exact", "observed", "observed+margin", "observed+arc", "observed+arc+margin")
"""`+arc`: the observed lookahead predicts the robot's own arcs (`--model-set
unicycle_step=arc`; for the `arc` conditions only); `+margin`: the shield's margin."""


def run_row(
    model: str, condition: str, rule: str, humans: list[int], margin: float, cases: int, seed: int
) -> dict:
    """One (model, condition, rule) row: its results per crowd size."""
    policy, cfg, _ = load_policy_or_baseline(str(ROOT / model))
    test = override(cfg, CONDITIONS[condition])
    margin = margin if rule.endswith("margin") else 0.0
    start = time.perf_counter()
    results = evaluate(
        str(ROOT / model) if condition in SENSE else policy,
        test,
        humans,
        cases,
        seed,
        progress=False,
        lookahead_model="exact" if rule == "exact" else "observed",
        shield_margin=margin,
        model_set=("unicycle_step=arc",) if "+arc" in rule else (),
        sense=SENSE.get(condition, "truth"),
    )
    return {
        "model": model,
        "model_sha256": model_sha256(ROOT / model),
        "condition": condition,
        "set": CONDITIONS[condition],
        "rule": rule,
        "shield_margin": margin,
        "cases": cases,
        "seed": seed,
        "seconds": time.perf_counter() - start,
        "results": [asdict(r) for r in results],
    }


def markdown(rows: list[dict]) -> str:
    """One line per row and crowd size."""
    out = [
        "| model | condition | rule | humans | success | collision | timeout | beeps "
        "| < 0.01 | < 0.05 |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        for r in row["results"]:
            out.append(
                f"| {row['model']} | {row['condition']} | {row['rule']} | {r['humans']} "
                f"| {r['success']:.3f} | {r['collision']:.3f} | {r['timeout']:.3f} "
                f"| {r['beeps']:.2f} | {r['close_001']:.3f} | {r['close_005']:.3f} |"
            )
    return "\n".join(out)


NAMES = {
    "models/metric/navformer-beep.zip": "metric navformer-beep, 4 people",
    "models/metric/navformer.zip": "metric navformer, 4 people",
    "models/navformer-beep.zip": "paper navformer-beep, 8 people",
}


def readme_table(rows: list[dict]) -> str:
    """The README's table: per model and condition (largest crowd) each rule's success /
    collision / share within 0.01."""
    out = [
        "| model | condition | " + " | ".join(RULES) + " |",
        "|---|---|" + "---:|" * len(RULES),
    ]
    for model, name in NAMES.items():
        for condition in CONDITIONS:
            cells = []
            for rule in RULES:
                hit = [
                    r
                    for r in rows
                    if (r["model"], r["condition"], r["rule"]) == (model, condition, rule)
                ]
                last = hit[-1]["results"][-1] if hit else None
                cells.append(
                    f"{last['success']:.3f} / {last['collision']:.3f} / {last['close_001']:.3f}"
                    if last
                    else "-"
                )
            if any(c != "-" for c in cells):
                out.append(f"| {name} | {condition} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=str(ROOT / "docs" / "robot-conditions.json"))
    parser.add_argument(
        "--models",
        help="comma-separated model files (default: every one; with --seeds, the shipped "
        "models whose seeds to run)",
    )
    parser.add_argument(
        "--seeds",
        action="store_true",
        help="instead, the shipped models' three training seeds in the nominal crowd (SEEDS), "
        "with the mean and 95 %% interval over them",
    )
    parser.add_argument("--readme", action="store_true", help="print the README's table only")
    args = parser.parse_args()
    path = Path(args.json)
    if args.readme:
        print(readme_table(json.loads(path.read_text())["rows"]))
        return
    doc = json.loads(path.read_text()) if path.exists() else {"rows": []}
    done = {
        (r["model_sha256"], r["condition"], r["rule"], r["cases"], r["seed"]) for r in doc["rows"]
    }
    # The robust models are measured over their seeds, under their own rule (--seeds).
    models = args.models.split(",") if args.models else [m for m in MODELS if "robust" not in m]
    if args.seeds:
        jobs = [
            (m, c, r)
            for s in SEEDS
            if not args.models or s in args.models.split(",")
            for m in (s, *SEEDS[s])
            if (ROOT / m).is_file()
            for c, r in (
                [(c, "observed+margin") for c in CONDITIONS]
                if "robust" in s
                else [("nominal", r) for r in RULES[:3]]
            )
            if not (c.startswith("arc") and "metric" not in m)
        ]
    else:
        jobs = [
            (m, c, r)
            for m in models
            for c in CONDITIONS
            for r in RULES
            if not (c.startswith("arc") and "metric" not in m)
            and ("+arc" not in r or c.startswith("arc"))
            and not (c in SENSE and r == "exact")
        ]
    for k, (model, condition, rule) in enumerate(jobs, 1):
        key = (model_sha256(ROOT / model), condition, rule, args.cases, args.seed)
        if key in done:
            continue
        humans, margin = MODELS[
            next(s for s in SEEDS if model in SEEDS[s]) if model not in MODELS else model
        ]
        if condition != "nominal":
            humans = humans[-1:]  # held-out crowds at the largest crowd only
        row = run_row(model, condition, rule, humans, margin, args.cases, args.seed)
        doc["rows"].append(row)
        write_text_atomic(path, json.dumps(doc, indent=1) + "\n")
        last = row["results"][-1]
        print(
            f"[{k}/{len(jobs)}] {model} {condition} {rule}: success {last['success']:.3f} "
            f"collision {last['collision']:.3f} at {last['humans']} ({row['seconds']:.0f} s)",
            flush=True,
        )
    print(markdown(doc["rows"]) if not args.seeds else over_seeds(doc["rows"], args))


def over_seeds(rows: list[dict], args: argparse.Namespace) -> str:
    """Each seeded model's rows as the mean and 95 % interval over its seeds, per condition
    and rule."""
    out = [
        "| model | condition | rule | humans | seeds | success | collision | < 0.01 |",
        "|---|---|---|---:|---:|---|---|---|",
    ]
    for shipped, others in SEEDS.items():
        for condition, rule in dict.fromkeys(
            (r["condition"], r["rule"]) for r in rows if r["model"] in (shipped, *others)
        ):
            picked = [
                r
                for r in rows
                if r["model"] in (shipped, *others)
                and r["condition"] == condition
                and r["rule"] == rule
                and (r["cases"], r["seed"]) == (args.cases, args.seed)
            ]
            if not picked:
                continue
            for k, size in enumerate(picked[0]["results"]):
                cells = []
                for metric in ("success", "collision", "close_001"):
                    mean, (lo, hi) = metric_ci95(metric, [r["results"][k][metric] for r in picked])
                    cells.append(f"{mean:.3f} [{lo:.3f}, {hi:.3f}]")
                out.append(
                    f"| {shipped} | {condition} | {rule} | {size['humans']} | {len(picked)} | "
                    + " | ".join(cells)
                    + " |"
                )
    return "\n".join(out)


if __name__ == "__main__":
    main()
