"""Two recipes' seeds compared through their decision_rules.py rows, paired by seed (E18).

Each arm is NAME=FILE,FILE,... of decision_rules.py JSONs and, with --models, the model files
of its seeds in seed order (the same crowd size and cases in every file). For every rule and
set of cases both arms ran: success and beeps per episode of each arm, mean [95 % over seeds],
and B minus A paired by seed.

Run: python experiments/paired_rules.py --a NAME=FILES --a-models M0,M1,M2
     --b NAME=FILES --b-models M0,M1,M2 [--json OUT]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from elevnav.evaluation.metrics import metric_ci95
from elevnav.io import write_text_atomic
from elevnav.stats import ci_text, mean_ci95


def arm_rows(files: list[str], models: list[str]) -> dict[tuple[str, str], list[dict]]:
    """(rule, set) -> the row of each of `models` in seed order, where every model has one."""
    rows = [r for f in files for r in json.loads(Path(f).read_text())["rows"]]
    by = {(r["model"], r["rule"], r["set"]): r for r in rows}
    keys = dict.fromkeys((r["rule"], r["set"]) for r in rows)
    return {k: [by[m, *k] for m in models] for k in keys if all((m, *k) in by for m in models)}


def compare(a: dict, b: dict) -> list[dict]:
    """Per (rule, set) in both arms: each arm's success and beeps, and B minus A by seed."""
    out = []
    for key in (k for k in a if k in b):
        row = {"rule": key[0], "set": key[1]}
        for metric in ("success", "beeps"):
            for name, arm in (("a", a[key]), ("b", b[key])):
                row[f"{name}_{metric}"] = metric_ci95(metric, [r[metric] for r in arm])
            diff = [rb[metric] - ra[metric] for ra, rb in zip(a[key], b[key])]
            row[f"b_minus_a_{metric}"] = mean_ci95(diff)
            row[f"b_minus_a_{metric}_by_seed"] = diff
        out.append(row)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    for arm in ("a", "b"):
        parser.add_argument(f"--{arm}", required=True, help="NAME=FILE,FILE,...")
        parser.add_argument(f"--{arm}-models", required=True, help="the seeds' model files")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    (na, fa), (nb, fb) = (x.split("=", 1) for x in (args.a, args.b))
    ma, mb = args.a_models.split(","), args.b_models.split(",")
    if len(ma) != len(mb):
        raise SystemExit("--a-models and --b-models: pairing by seed needs as many models each")
    rows = compare(arm_rows(fa.split(","), ma), arm_rows(fb.split(","), mb))
    print(
        f"| rule | cases | {na}: success / beeps | {nb}: success / beeps | {nb} minus {na}: "
        "success | beeps |"
    )
    print("|---|---|---|---|---|---|")
    n = len(ma)
    for r in rows:
        cell = {
            k: ci_text(*v, 3 if "success" in k else 2, n)
            for k, v in r.items()
            if isinstance(v, tuple)
        }
        print(
            f"| {r['rule']} | {r['set']} | {cell['a_success']} / {cell['a_beeps']} "
            f"| {cell['b_success']} / {cell['b_beeps']} | {cell['b_minus_a_success']} "
            f"| {cell['b_minus_a_beeps']} |"
        )
    if args.json:
        arms = {
            arm: {"name": name, "files": files.split(","), "models": models}
            for arm, name, files, models in (("a", na, fa, ma), ("b", nb, fb, mb))
        }
        write_text_atomic(args.json, json.dumps(arms | {"rows": rows}, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
