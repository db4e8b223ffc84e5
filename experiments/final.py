"""The final test set: each shipped model of these tables scored once on the `final` case
stream, which no experiment, setting choice or tie-break reads (`elevnav evaluate --split
final`; seeds (0, PHASES["final"], case)). 1000 cases per crowd size, the model's own
decision rule (the file's: one step ahead, shielded, the exact lookahead it was trained
with, unless it records another, as the metric exit model's search on the observed crowd
model), in its own world (uniform placement) and, for the exit models, with the crowd by
the door (`-door`) and with two people waiting on the landing (`-landing`: 2 of 7-10 in the
paper world, of 3-6 in the metric one).
A name whose model's SHA-256 already has a
final result there is not scored again: the script refuses, so a figure on the final cases
is never the best of several looks. Writes docs/final/<name>.json and prints the table the
README carries (tests/test_evaluation.py checks the two agree).

Run: python experiments/final.py [NAME ...]   (names: score only these, e.g. in parallel)
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

from elevnav.evaluation import decision_rule, evaluate, model_sha256, results_json
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs/final"
PAPER, METRIC, LANDING, METRIC_LANDING = [5, 6, 7, 8], [1, 2, 3, 4], [7, 8, 9, 10], [3, 4, 5, 6]
DOOR = {"placement": "door"}
OUTSIDE = {"landing_humans": 2, "crowd": (7, 10)}  # 2 of 7-10 people wait on the landing
METRIC_OUTSIDE = {"landing_humans": 2, "crowd": (3, 6)}  # 2 of 3-6 (1-4 inside)
ONE_STEP = "docs/experiments/exit/metric-navformer-beep-seed0.zip"
# name: (model, crowd sizes, what the test world changes from the model's)
MODELS: dict[str, tuple[str, list[int], dict]] = {
    "navformer-beep": ("models/navformer-beep.zip", PAPER, {}),
    "metric-navformer-beep": ("models/metric/navformer-beep.zip", METRIC, {}),
    # The same networks deciding as a robot can (E27): a search 2 deep over the 4 best actions
    # on the observed crowd model, with the shield's margin (0.05; 0.01 m in the metric world).
    "navformer-beep-searched": ("models/navformer-beep-searched.zip", PAPER, {}),
    "metric-navformer-beep-searched": ("models/metric/navformer-beep-searched.zip", METRIC, {}),
    # The paper-world rule one step deeper (E33: 3 deep over the 4 best actions).
    "navformer-beep-deep": ("models/navformer-beep-deep.zip", PAPER, {}),
    "navformer-beep-deep-door": ("models/navformer-beep-deep.zip", [8], DOOR),
    "exit-navformer-beep": ("models/exit-navformer-beep.zip", PAPER, {}),
    "exit-navformer-beep-door": ("models/exit-navformer-beep.zip", PAPER, DOOR),
    # The shipped metric exit model's network one step ahead (its file until E24; the same
    # network now ships deciding by a search on the observed crowd model, below).
    "metric-exit-navformer-beep": (ONE_STEP, METRIC, {}),
    "metric-exit-navformer-beep-door": (ONE_STEP, METRIC, DOOR),
    "metric-exit-navformer-beep-searched": ("models/metric/exit-navformer-beep.zip", METRIC, {}),
    "metric-exit-navformer": ("models/metric/exit-navformer.zip", METRIC, {}),
    "metric-exit-navformer-door": ("models/metric/exit-navformer.zip", METRIC, DOOR),
    "exit-navformer": ("models/exit-navformer.zip", PAPER, {}),
    "exit-navformer-door": ("models/exit-navformer.zip", PAPER, DOOR),
    "exit-navformer-landing": ("models/exit-navformer.zip", LANDING, OUTSIDE),
    "exit-navformer-beep-landing": ("models/exit-navformer-beep.zip", LANDING, OUTSIDE),
    "exit-navformer-beep-landing-door": (
        "models/exit-navformer-beep.zip",
        LANDING,
        OUTSIDE | DOOR,
    ),
    "metric-exit-navformer-beep-landing": (
        "models/metric/exit-navformer-beep.zip",
        METRIC_LANDING,
        METRIC_OUTSIDE,
    ),
    "metric-exit-navformer-landing": (
        "models/metric/exit-navformer.zip",
        METRIC_LANDING,
        METRIC_OUTSIDE,
    ),
    "metric-exit-navformer-beep-landing-door": (
        "models/metric/exit-navformer-beep.zip",
        METRIC_LANDING,
        METRIC_OUTSIDE | DOOR,
    ),
}
CASES = 1000


def main() -> None:
    only = sys.argv[1:]
    unknown = sorted(set(only) - set(MODELS))
    if unknown:
        raise SystemExit(f"final.py: no shipped model named {unknown[0]!r}; known: {list(MODELS)}")
    for name, (model, humans, changes) in MODELS.items():
        if only and name not in only:
            continue
        path = ROOT / model
        out = OUT / f"{name}.json"
        sha = model_sha256(path)
        if out.exists() and json.loads(out.read_text()).get("model_sha256") == sha:
            print(f"{name}: scored on the final cases already ({out}); not again")
            continue
        policy, cfg, label = load_policy_or_baseline(str(path))
        cfg = replace(cfg, **changes)
        results = evaluate(policy, cfg, humans, CASES, seed=0, split="final")
        doc = results_json(label, 0, results, cfg, str(path), decision_rule(policy, True), "final")
        write_text_atomic(out, doc)
        print(f"wrote {out}")
    for name in only or MODELS:
        data = json.loads((OUT / f"{name}.json").read_text())
        cells = ", ".join(
            f"{r['humans']}: {r['success']:.3f} / {r['collision']:.3f}" for r in data["results"]
        )
        print(f"| {name} | {cells} |")


if __name__ == "__main__":
    main()
