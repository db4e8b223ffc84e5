"""How wide is the way into a "free" door? Beeps by the clearance the way leaves (issue 9: the
beeps where the way is free).

A scene is free when the flood fill of SPEC.md section 1 finds a collision-free path in with
everybody standing still; the path may pass a human by a hair. Here each free scene of
decision_rules.py (8 humans, the first FREE random scenes, seed 0) gets its clearance: the
widest margin M of MARGINS for which the way stays free with every human M fatter
(`elevnav.world.reach.way_clearances`: the robot keeping M more from each person, walls as
before). Each model runs the scenes (shielded, test seed 0, one step ahead or with a decision
rule) and the table gives per clearance band the scenes, beeps per episode and success. If the
beeps left sit where the way is tight, they are a judgement about squeezing past a person, not
a habit.

Run: python experiments/tight_ways.py [--models models/navformer-beep.zip,...] [--free 200]
     [--rules plain,depth3-beam4] [--workers 2] [--set reward_beep_free=-0.5 ...] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from decision_rules import RULE, case_sets, models_and_world, run

from elevnav.config import to_dict
from elevnav.evaluation import model_sha256
from elevnav.evaluation.metrics import metric_ci95
from elevnav.io import write_text_atomic
from elevnav.rollout import Episode
from elevnav.world.reach import way_clearances

ROOT = Path(__file__).resolve().parents[1]
MARGINS = (0.1, 0.25, 0.5, 1.0)
"""Clearance margins, in the world's units (a robot radius is 1)."""


def bands(clearance: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """The clearance bands: (label, which scenes)."""
    edges = (0.0, *MARGINS)
    out = [(f"{lo:g} to {hi:g}", clearance == lo) for lo, hi in zip(edges, edges[1:], strict=False)]
    return out + [(f">= {MARGINS[-1]:g}", clearance >= MARGINS[-1])]


def figures(episodes: list[Episode], which: np.ndarray) -> dict:
    """Scenes, beeps per episode and success of the `which` episodes."""
    picked = [e for e, w in zip(episodes, which, strict=True) if w]
    won = [float(e.event == "success") for e in picked]
    return {
        "scenes": len(picked),
        "beeps": float(np.mean([e.beeps for e in picked])) if picked else None,
        "success": float(np.mean(won)) if picked else None,
        "success_ci95": metric_ci95("success", won)[1] if len(picked) > 1 else None,
    }


def over_models(rows: list[dict], models: list[str]) -> list[dict]:
    """Per rule and band: beeps and success, mean [95 %] over `models` (a recipe's seeds)."""
    out = []
    for rule, band in dict.fromkeys((r["rule"], r["band"]) for r in rows):
        mine = [r for r in rows if (r["rule"], r["band"]) == (rule, band) and r["scenes"]]
        if len(mine) < len(models):  # an empty band
            continue
        beeps, beeps_ci = metric_ci95("beeps", [r["beeps"] for r in mine])
        success, success_ci = metric_ci95("success", [r["success"] for r in mine])
        out.append(
            {"rule": rule, "band": band, "scenes": mine[0]["scenes"], "beeps": beeps}
            | {"beeps_ci95": beeps_ci, "success": success, "success_ci95": success_ci}
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--models", default="models/navformer-beep.zip", help="comma-separated")
    parser.add_argument("--humans", type=int, default=8)
    parser.add_argument("--free", type=int, default=200)
    parser.add_argument("--rules", default="plain", help="plain and/or decision_rules' rules")
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument(
        "--set", action="append", default=[], help="a world field, e.g. reward_beep=-0.3"
    )
    parser.add_argument("--json", type=Path, default=ROOT / "docs" / "tight-ways.json")
    args = parser.parse_args()
    rules = args.rules.split(",")
    if unknown := {r for r in rules if r != "plain" and not RULE.fullmatch(r)}:
        raise SystemExit(f"--rules: unknown rule {', '.join(sorted(unknown))}")
    models, cfg = models_and_world(args.models, args.set)
    free = case_sets(["free"], args.humans, 0, args.free, args.set)["free"]
    humans = np.stack([s.humans for s in free[2]])  # one crowd size
    robots = np.stack([s.robot for s in free[2]])
    clearance = way_clearances(cfg, humans, np.ones(humans.shape[:2], bool), robots, MARGINS)
    jobs = [(m, r) for m in models for r in rules]
    with ProcessPoolExecutor(args.workers) as pool:
        futures = {
            job: pool.submit(run, str(ROOT / job[0]), job[1], free, args.set) for job in jobs
        }
        got = {job: f.result() for job, f in futures.items()}
    sha = {m: model_sha256(ROOT / m) for m in models}
    rows = [
        {"model": m, "model_sha256": sha[m], "rule": r, "band": label} | figures(got[m, r], which)
        for m, r in jobs
        for label, which in [*bands(clearance), ("all", clearance >= 0)]
    ]
    doc = {
        "models": models,
        "humans": args.humans,
        "free": args.free,
        "test_seed": 0,
        "shield": True,
        "margins": list(MARGINS),
        "clearance": clearance.tolist(),
        "world": to_dict(cfg),
        "rows": rows,
        "over_models": over_models(rows, models) if len(models) > 1 else [],
    }
    write_text_atomic(args.json, json.dumps(doc, indent=2) + "\n")
    print(markdown(doc))
    print(f"wrote {args.json}")


def markdown(doc: dict) -> str:
    """Per model, rule and clearance band: scenes, beeps per episode and success."""
    lines = [
        f"{doc['free']} free scenes of {doc['humans']} humans by the clearance the way in "
        "leaves (shielded, test seed 0)",
        "",
        "| model | rule | clearance | scenes | beeps | success |",
        "|---|---|---|---:|---:|---:|",
    ]
    for r in doc["rows"]:
        if r["scenes"]:
            lines.append(
                f"| {r['model']} | {r['rule']} | {r['band']} | {r['scenes']} "
                f"| {r['beeps']:.2f} | {r['success']:.3f} |"
            )
    if doc["over_models"]:
        lines += [
            "",
            "Over the models (mean [95 % over models]):",
            "",
            "| rule | clearance | scenes | beeps | success |",
            "|---|---|---:|---|---|",
        ]
        for r in doc["over_models"]:
            (blo, bhi), (slo, shi) = r["beeps_ci95"], r["success_ci95"]
            lines.append(
                f"| {r['rule']} | {r['band']} | {r['scenes']} | {r['beeps']:.2f} [{blo:.2f}, "
                f"{bhi:.2f}] | {r['success']:.3f} [{slo:.3f}, {shi:.3f}] |"
            )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
