"""Two changes to how a value model decides, at test time (issue 9: the door crowd, the beep
used where the way is free).

- `gate`: the beep is allowed only where the way in is blocked now, by the flood fill of
  SPEC.md section 1 (`elevnav.world.reach.way_blocked`) on the humans' current places
  (`ValuePolicy(beep_gate=True)`). If the beeps where the way is free were habit, a gate
  would remove them at no cost in success.
- `depth2`: a two-step lookahead (`ValuePolicy(depth=2)`). Every action is stepped through
  the world, then the model's own one-step lookahead scores the best next action there:
  Q(s, a) = r + discount * max_a' [r' + discount * V(s'')]. If the door crowd's failures
  (stuck, not slow: E12) came from the one-step lookahead's myopia, one more step would lift
  them. It costs 34 times the network calls.
- `depthD-beamK`: a search D steps deep over the K best actions by the one-step score at each
  level (`ValuePolicy(depth=D, beam=K)`); `gate+depthD[-beamK]`: the gate on such a search
  (judged on the first step only).

All keep the safety shield. Each model runs plain and with each rule on four sets of cases with
HUMANS humans (shielded, test seed 0, the default world): the first CASES test cases with the
crowd by the door and uniform, and the first FREE free and blocked random scenes of
experiments/free_door_beeps.py. Each rule's success is paired with the plain model's case by
case: the mean difference with its 95 % interval over the cases.

Run: python experiments/decision_rules.py [--models models/navformer-beep.zip,...] [--humans 8]
     [--cases 500] [--free 200] [--rules gate,depth2] [--sets door,uniform,free,blocked]
     [--workers 2] [--set reward_beep=-0.3 ...] [--json docs/decision-rules.json]
The JSON is rewritten as each run of a model on a set finishes (a progress line each), so an
interrupted run keeps what it finished. Rows already in the JSON (the same model file, crowd
size, cases and world) are kept, not run again (the plain model runs again for the pairing
where a rule is new); the code is not part of that key, so after changing a rule delete its
rows. With several models (a recipe's seeds) it also gives the mean over them.
"""

from __future__ import annotations

import argparse
import json
import re
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import torch
from free_door_beeps import split_cases
from placement import test_world

from elevnav.config import override, to_dict
from elevnav.evaluation import case_indices, case_scenarios, model_sha256
from elevnav.evaluation.metrics import RATE
from elevnav.io import write_text_atomic
from elevnav.policies import load_policy_or_baseline
from elevnav.policies.value import ValuePolicy
from elevnav.rollout import Episode, run_episodes
from elevnav.stats import UNBOUNDED, mean_ci95
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import World
from elevnav.world.scenarios import Scenario

ROOT = Path(__file__).resolve().parents[1]
RULE = re.compile(
    r"(?P<gate>gate)|(?P<gated>gate\+)?depth(?P<depth>[1-9])(-beam(?P<beam>[1-9]\d?))?"
)
"""gate, a search D steps deep (depthD), over the K best actions per level (depthD-beamK), or
the gate on a search (gate+depthD-beamK)."""
SETS = ("door", "uniform", "free", "blocked")


CaseSet = tuple[str, list[int], list[Scenario]]
"""A placement, episode indices and their scenes."""

Job = tuple[str, str, str]
"""A model, a rule and a set of cases."""


def world(placement: str, overrides: list[str]) -> WorldConfig:
    """The test world on `placement` with the `--set` `overrides`."""
    return override(test_world(placement), overrides)


def models_and_world(models: str, overrides: list[str]) -> tuple[list[str], WorldConfig]:
    """The comma-separated `--models` (value model files in the repository) and the uniform
    test world with the `--set` `overrides`; a SystemExit names a bad one."""
    files = models.split(",")
    for m in files:
        if not m.endswith(".zip") or not (ROOT / m).is_file():
            raise SystemExit(f"--models: {m} is no value model (.zip) in the repository")
    try:
        return files, world("uniform", overrides)
    except ValueError as error:
        raise SystemExit(f"--set: {error}") from None


def run(model: str, rule: str, cases: CaseSet, overrides: list[str]) -> list[Episode]:
    """The episodes of `model` (plain or with `rule`) on `cases` (test seed 0) in the test
    world with `overrides`."""
    placement, indices, scenes = cases
    torch.set_num_threads(1)
    cfg = world(placement, overrides)
    policy = load_policy_or_baseline(model, cfg)[0]
    assert isinstance(policy, ValuePolicy), "decision rules act on value models"
    match = RULE.fullmatch(rule)
    parts = match.groupdict() if match else {}  # plain: no match
    policy.search(int(parts.get("depth") or 1), int(parts["beam"]) if parts.get("beam") else None)
    policy.beep_gate |= bool(parts.get("gate") or parts.get("gated"))  # or trained with it
    n_max = max(len(s.humans) for s in scenes)
    return run_episodes(World(cfg), policy, indices, 0, "test", (0, 0), n_max, scenarios=scenes)


def case_sets(
    names: list[str], humans: int, cases: int, free: int, overrides: list[str]
) -> dict[str, CaseSet]:
    """The sets `names` of SETS: the door and uniform test cases (the episodes `evaluate`
    runs), the free and blocked scenes (as free_door_beeps.py runs them, drawn only when
    asked for: sorting them runs the flood fill on every scene drawn)."""
    tests = list(case_indices(humans, cases))
    split = (
        split_cases(world("uniform", overrides), humans, free)
        if {"free", "blocked"} & {*names}
        else {}
    )
    out: dict[str, CaseSet] = {}
    for name in names:
        if name in ("door", "uniform"):
            out[name] = (name, tests, case_scenarios(world(name, overrides), humans, cases, 0))
        else:
            out[name] = ("uniform", list(range(free)), split[name])
    return out


def row(episodes: list[Episode], plain: list[Episode]) -> dict:
    """Success, collisions and beeps of `episodes`, and their success minus `plain`'s, by case."""
    won = np.array([e.event == "success" for e in episodes], dtype=float)
    base = np.array([e.event == "success" for e in plain], dtype=float)
    diff, ci = mean_ci95(list(won - base), UNBOUNDED)
    return {
        "success": float(won.mean()),
        "success_ci95": mean_ci95(list(won), RATE)[1],
        "collision": float(np.mean([e.event == "collision" for e in episodes])),
        "beeps": float(np.mean([e.beeps for e in episodes])),
        "minus_plain": diff,
        "minus_plain_ci95": ci,
    }


def cached_rows(path: Path, setup: dict) -> dict[tuple[str, str, str], dict]:
    """(model SHA-256, rule, set) -> its row from an earlier run written to `path` with the
    same `setup` (crowd size, cases, free scenes, world), so a rerun runs only what is new."""
    if not path.is_file():
        return {}
    doc = json.loads(path.read_text())
    if {k: doc.get(k) for k in setup} != setup:
        return {}
    return {(r["model_sha256"], r["rule"], r["set"]): r for r in doc["rows"]}


def over_models(rows: list[dict], models: list[str]) -> list[dict]:
    """Per rule and set: success and the difference from plain, mean [95 %] over `models`
    (e.g. a recipe's training seeds)."""
    out = []
    for rule, name in dict.fromkeys((r["rule"], r["set"]) for r in rows):
        mine = [
            next(r for r in rows if (r["model"], r["rule"], r["set"]) == (m, rule, name))
            for m in models
        ]
        success, success_ci = mean_ci95([r["success"] for r in mine], RATE)
        diff, diff_ci = mean_ci95([r["minus_plain"] for r in mine])
        out.append(
            {"rule": rule, "set": name, "success": success, "success_ci95": success_ci}
            | {"beeps": float(np.mean([r["beeps"] for r in mine]))}
            | {"minus_plain": diff, "minus_plain_ci95": diff_ci}
            | {"by_model": [r["minus_plain"] for r in mine]}
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--models", default="models/navformer-beep.zip", help="comma-separated")
    parser.add_argument("--humans", type=int, default=8)
    parser.add_argument("--cases", type=int, default=500)
    parser.add_argument("--free", type=int, default=200)
    parser.add_argument("--rules", default="gate,depth2")
    parser.add_argument("--sets", default=",".join(SETS))
    parser.add_argument("--workers", type=int, default=2, help="processes")
    parser.add_argument(
        "--set", action="append", default=[], help="a world field, e.g. reward_beep=-0.3"
    )
    parser.add_argument("--json", type=Path, default=ROOT / "docs" / "decision-rules.json")
    args = parser.parse_args()
    rules = args.rules.split(",")
    if unknown := {r for r in rules if not RULE.fullmatch(r)}:
        raise SystemExit(
            f"--rules: unknown rule {', '.join(sorted(unknown))}; known: gate, depthD, "
            "depthD-beamK (a search D steps deep over the K best actions per level), "
            "gate+depthD[-beamK]"
        )
    models, uniform = models_and_world(args.models, args.set)
    names = args.sets.split(",")
    if unknown := set(names) - set(SETS):
        raise SystemExit(f"--sets: unknown set {', '.join(sorted(unknown))}; known: {list(SETS)}")
    sets = case_sets(names, args.humans, args.cases, args.free, args.set)
    setup = {"humans": args.humans, "cases": args.cases, "free": args.free}
    setup["world"] = to_dict(uniform)
    sha = {m: model_sha256(ROOT / m) for m in models}
    earlier = cached_rows(args.json, setup)
    wanted = [(m, r, n) for m in models for r in ["plain", *rules] for n in sets]
    new = [(m, r, n) for m, r, n in wanted if (sha[m], r, n) not in earlier]
    jobs = list(dict.fromkeys(j for m, r, n in new for j in ((m, "plain", n), (m, r, n))))
    setup |= {
        "test_seed": 0,
        "shield": True,
        "sets": {n: {"placement": p, "cases": len(k)} for n, (p, k, _) in sets.items()},
    }
    got: dict[Job, list[Episode]] = {}
    with ProcessPoolExecutor(args.workers) as pool:
        futures = {
            pool.submit(run, str(ROOT / job[0]), job[1], sets[job[2]], args.set): job
            for job in jobs
        }
        for done, future in enumerate(as_completed(futures), 1):
            job = futures[future]
            got[job] = future.result()
            partial = document(setup, rows_so_far(wanted, got, earlier, sha), models, False)
            write_text_atomic(args.json, json.dumps(partial, indent=2) + "\n")  # resumable
            won = np.mean([e.event == "success" for e in got[job]])
            print(f"[{done}/{len(jobs)}] {' '.join(job)}: success {won:.3f}", flush=True)
    doc = document(setup, rows_so_far(wanted, got, earlier, sha), models, True)
    write_text_atomic(args.json, json.dumps(doc, indent=2) + "\n")
    print(markdown(doc))
    print(f"wrote {args.json}")


def rows_so_far(
    wanted: list[Job],
    got: dict[Job, list[Episode]],
    earlier: dict[tuple[str, str, str], dict],
    sha: dict[str, str],
) -> list[dict]:
    """The rows of `wanted` known now: from an earlier run, or run here with their plain
    pairing (a row whose rule or plain episodes are still running is left out)."""
    out = []
    for m, r, n in wanted:
        if (m, r, n) in got and (m, "plain", n) in got:
            figures = row(got[m, r, n], got[m, "plain", n])
        elif (sha[m], r, n) in earlier:
            figures = earlier[sha[m], r, n]
        else:
            continue
        out.append(
            {"model": m, "model_sha256": sha[m], "rule": r, "set": n} | figures | {"model": m}
        )
    return out


def document(setup: dict, rows: list[dict], models: list[str], final: bool) -> dict:
    """The JSON document: the setup, the rows and, once every row is in (`final`), their mean
    over several models."""
    means = over_models(rows, models) if final and len(models) > 1 else []
    return setup | {"rows": rows, "over_models": means}


def markdown(doc: dict) -> str:
    """The tables: success, beeps and the paired difference per model, rule and set of
    cases; then the mean over the models."""
    lines = [
        f"{doc['humans']} humans, shielded, test seed 0; success minus the plain model's on "
        "the same cases, mean [95 % over cases]",
        "",
        "| model | rule | cases | n | success | beeps | minus plain |",
        "|---|---|---|---:|---:|---:|---|",
    ]
    for r in doc["rows"]:
        lo, hi = r["minus_plain_ci95"]
        lines.append(
            f"| {r['model']} | {r['rule']} | {r['set']} | {doc['sets'][r['set']]['cases']} "
            f"| {r['success']:.3f} | {r['beeps']:.2f} | {r['minus_plain']:+.3f} "
            f"[{lo:+.3f}, {hi:+.3f}] |"
        )
    if doc["over_models"]:
        lines += [
            "",
            "Over the models (mean [95 % over models]):",
            "",
            "| rule | cases | success | beeps | minus plain | by model |",
            "|---|---|---|---:|---|---|",
        ]
        for r in doc["over_models"]:
            (slo, shi), (lo, hi) = r["success_ci95"], r["minus_plain_ci95"]
            lines.append(
                f"| {r['rule']} | {r['set']} | {r['success']:.3f} [{slo:.3f}, {shi:.3f}] "
                f"| {r['beeps']:.2f} | {r['minus_plain']:+.3f} [{lo:+.3f}, {hi:+.3f}] "
                f"| {' / '.join(f'{d:+.3f}' for d in r['by_model'])} |"
            )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
