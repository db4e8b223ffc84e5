"""Compare the arms of one or more sweeps, paired by training seed (E4 in docs/experiments.md).

An arm is a sweep folder and a setting of its grid (the part of a trial's folder name after
the seed). For each arm: validation success at every validation episode and the best, mean
and 95 % interval over seeds; and the last validation's and the best's paired difference
from the reference arm (same seed, same validation cases), so seed-to-seed spread cancels.

Reads SWEEP/trials/*/summary.json (a sweep folder, or its copy in docs/experiments/), and
any arm given as run summaries, `--arm NAME=FILE,FILE,...` (each file its seed's, e.g. the
shipped models' VARIANT.summary.json and models/seeds/VARIANT-seedK.summary.json).
Run: python experiments/paired_arms.py [SWEEP ...] [--arm NAME=FILES ...] --reference ARM
     [--json OUT]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

from elevnav.evaluation.metrics import RATE
from elevnav.io import write_text_atomic
from elevnav.stats import ci_text, mean_ci95
from elevnav.train.sweep import parse_trial_name


def load_arms(sweeps: list[Path]) -> dict[str, dict[int, dict]]:
    """arm -> seed -> the trial's summary, for every finished trial of `sweeps`."""
    arms: dict[str, dict[int, dict]] = defaultdict(dict)
    for sweep in sweeps:
        for path in sorted(sweep.glob("trials/*/summary.json")):
            _, seed, setting = parse_trial_name(path.parent.name)
            arms[f"{sweep.name}/{setting or 'base'}"][seed] = json.loads(path.read_text())
    return dict(arms)


def load_files(spec: str) -> tuple[str, dict[int, dict]]:
    """An arm from `NAME=FILE,FILE,...`: name, and seed -> the run summary of that seed."""
    name, sep, files = spec.partition("=")
    if not sep or not name or not files:
        raise ValueError(f"--arm {spec!r} must look like NAME=FILE[,FILE...]")
    trials: dict[int, dict] = {}
    for path in files.split(","):
        summary = json.loads(Path(path).read_text())
        if int(summary["seed"]) in trials:
            raise ValueError(f"--arm {name}: two summaries of seed {summary['seed']}")
        trials[int(summary["seed"])] = summary
    return name, trials


def _best(summary: dict) -> float:
    return summary["best"]["success"]


def _last(summary: dict) -> float:
    return summary["validation"][-1]["success"]


def compare(arms: dict[str, dict[int, dict]], reference: str) -> list[dict]:
    """One row per arm: success by validation episode and best (mean, interval, per seed) and
    the last validation's and the best's difference from `reference` over the seeds both
    have."""
    if reference not in arms:
        raise ValueError(f"no arm {reference!r}; the arms: {', '.join(sorted(arms))}")
    rows = []
    for arm, trials in sorted(arms.items()):
        seeds = sorted(trials)
        by_episode: dict[int, list[float]] = defaultdict(list)
        for s in seeds:
            for v in trials[s]["validation"]:
                by_episode[v["episode"]].append(v["success"])
        best = [_best(trials[s]) for s in seeds]
        ref = arms[reference]
        paired = [s for s in seeds if s in ref]
        diffs = {
            "last": [_last(trials[s]) - _last(ref[s]) for s in paired],
            "best": [_best(trials[s]) - _best(ref[s]) for s in paired],
        }
        rows.append(
            {
                "arm": arm,
                "seeds": seeds,
                "success_by_episode": {
                    str(e): {"values": v, "mean_ci95": mean_ci95(v, RATE)}
                    for e, v in sorted(by_episode.items())
                    if len(v) == len(seeds)
                },
                "best": {"values": best, "mean_ci95": mean_ci95(best, RATE)},
                "minutes": [trials[s]["minutes"] for s in seeds],
                "minutes_to_095": [trials[s]["minutes_to_success"]["0.95"] for s in seeds],
                "vs_reference": {
                    "seeds": paired,
                    **{k: {"values": d, "mean_ci95": mean_ci95(d)} for k, d in diffs.items()},
                }
                if paired and arm != reference
                else None,
            }
        )
    return rows


def markdown(rows: list[dict], reference: str) -> str:
    episodes = sorted({int(e) for r in rows for e in r["success_by_episode"]})
    head = " | ".join(f"success at {e}" for e in episodes)
    lines = [
        f"| arm | seeds | {head} | best | minutes to 0.95 "
        f"| minus {reference}, paired: last / best |",
        "|---|---|" + "---|" * len(episodes) + "---|---|---|",
    ]
    for r in rows:
        n = len(r["seeds"])
        cells = [
            ci_text(*r["success_by_episode"][str(e)]["mean_ci95"], 3, n)
            if str(e) in r["success_by_episode"]
            else ""
            for e in episodes
        ]
        vs = r["vs_reference"]
        per_seed = " / ".join(f"{v:.3f}" for v in r["best"]["values"])
        best = f"{ci_text(*r['best']['mean_ci95'], 3, n)} ({per_seed})"
        diff = (
            " / ".join(ci_text(*vs[k]["mean_ci95"], 3, len(vs["seeds"])) for k in ("last", "best"))
            if vs
            else ""
        )
        seeds = ",".join(map(str, r["seeds"]))
        to_095 = " / ".join("never" if m is None else f"{m:.1f}" for m in r["minutes_to_095"])
        lines.append(f"| {r['arm']} | {seeds} | {' | '.join(cells)} | {best} | {to_095} | {diff} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("sweeps", nargs="*", type=Path)
    parser.add_argument("--arm", action="append", default=[], help="NAME=FILE,FILE,...")
    parser.add_argument("--reference", required=True, help="the arm the others are paired with")
    parser.add_argument("--json", help="also write the rows here")
    args = parser.parse_args()
    try:
        arms = load_arms(args.sweeps) | dict(load_files(spec) for spec in args.arm)
        rows = compare(arms, args.reference)
    except ValueError as err:
        parser.error(str(err))
    print(markdown(rows, args.reference))
    if args.json:
        write_text_atomic(Path(args.json), json.dumps({"rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
