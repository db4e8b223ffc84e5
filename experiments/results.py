"""Write docs/results.md: Tables I and II for the baselines and the shipped models, beside
the paper's numbers, with the uniform and the door placement.

Run: python experiments/results.py            (evaluates what is missing: all of it in about
                                              20 minutes here)
     python experiments/results.py --reuse     (re-renders from docs/results/*.json)
Every JSON comes from `elevnav evaluate POLICY [--set placement=door] --json OUT` (seed 0,
1000 test cases per crowd size 5-8); one that holds the same model's (SHA-256) results in
the same world is kept.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from placement import cached

from elevnav.config import replace
from elevnav.evaluation.paper import PAPER, PAPER_COLUMNS
from elevnav.io import write_text_atomic
from elevnav.policies import BASELINES, load_policy_or_baseline
from elevnav.stats import wilson
from elevnav.world.config import WorldConfig

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results"
EPISODES = 1000
POLICIES = {
    "ORCA": "orca",
    "ORCA + rule-based beep": "orca-beep",
    "SARL": "models/sarl.zip",
    "SARL (w/ beep)": "models/sarl-beep.zip",
    "NavFormer": "models/navformer.zip",
    "NavFormer (w/ beep)": "models/navformer-beep.zip",
}
# The same variants trained with the paper's full schedule (100 SGD batches per RL episode,
# not 10): lower here, within the seed spread; see models/README.md.
POLICIES.update(
    {
        f"{label}, full schedule": f"models/full/{Path(path).name}"
        for label, path in list(POLICIES.items())[2:]
    }
)
# navformer-beep trained with a beep priced by need (E19; not the paper's reward).
POLICIES["NavFormer (w/ beep priced by need)"] = "models/navformer-beep-need.zip"


def _json(policy: str, placement: str) -> Path:
    full = "-full" if Path(policy).parent.name == "full" else ""
    return OUT / f"{Path(policy).stem}{full}-{placement}.json"


def own_world(policy: str, placement: str) -> WorldConfig:
    """The world `elevnav evaluate POLICY --set placement=PLACEMENT` runs in: a model's own
    (the one it was trained in), a baseline's the paper preset's, on that placement."""
    return replace(load_policy_or_baseline(policy)[1], placement=placement)


def evaluate_all() -> None:
    """Every row's JSON, evaluated unless it holds this model's results (SHA-256) in this
    world for EPISODES cases per size already."""
    OUT.mkdir(parents=True, exist_ok=True)
    for placement in ("uniform", "door"):
        for policy in POLICIES.values():
            out = _json(policy, placement)
            model = policy if policy in BASELINES else str(ROOT / policy)
            if cached(out, model, EPISODES, own_world(model, placement)):
                continue
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "elevnav",
                    "evaluate",
                    policy,
                    "--set",
                    f"placement={placement}",
                    "--episodes",
                    str(EPISODES),
                    "--json",
                    str(out),
                    "--quiet",
                ],
                check=True,
                cwd=ROOT,
                stdout=subprocess.DEVNULL,
            )
            print(f"{policy}, {placement} placement: evaluated", flush=True)


SIZES = (5, 6, 7, 8)


def _results(policy: str, placement: str) -> list[dict]:
    return json.loads(_json(policy, placement).read_text())["results"]


def _table(placement: str, columns: list[tuple[str, str, int]], paper: dict[str, int]) -> str:
    """One row per method, a group of `columns` (header, result key, digits) per crowd size,
    one figure a cell; the paper's rows (its columns `paper`: name -> index) in italics."""
    head = " | ".join(f"{n} humans: {h}" for n in SIZES for h, _, _ in columns)
    lines = [f"| method | {head} |", "|---|" + "---:|" * (len(SIZES) * len(columns))]
    for label, policy in POLICIES.items():
        res = _results(policy, placement)
        cells = [f"{r[key]:.{d}f}" for r in res for _, key, d in columns]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
        if placement == "uniform" and label in PAPER:
            rows = [None] + PAPER[label]  # the paper has no 5-human column
            cells = [
                "-" if row is None or key not in paper else f"{row[paper[key]]:.{d}f}"
                for row in rows
                for _, key, d in columns
            ]
            lines.append(f"| *paper: {label}* | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def tables(placement: str) -> str:
    """Table I (efficiency), Table II (safety and reward) and the beeps, in the paper's shape."""
    efficiency = [("success", "success", 2), ("timeout", "timeout", 2), ("time (s)", "time", 2)]
    safety = [("collision", "collision", 2), ("reward", "reward", 2)]
    beeps = [("beeps", "beeps", 2), ("closest approach", "closest_approach", 2)]
    return "\n\n".join(
        [
            "**Table I: efficiency** (success and timeout rate, mean time of the successes)",
            _table(placement, efficiency, PAPER_COLUMNS),
            "**Table II: safety and reward** (collision rate, mean discounted total reward)",
            _table(placement, safety, PAPER_COLUMNS),
            "**Beeps per episode and the closest approach** (ours; the paper has neither)",
            _table(placement, beeps, {}),
        ]
    )


def plot_success(path: Path) -> Path:
    """Success against crowd size, each point with its 95 % interval over the test cases."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, placement in zip(axes, ("uniform", "door")):
        for k, (label, policy) in enumerate(POLICIES.items()):
            if "full schedule" in label:
                continue
            res = _results(policy, placement)
            x = np.array([r["humans"] for r in res]) + (k - 2.5) * 0.05
            y = np.array([r["success"] for r in res])
            lo, hi = np.array([wilson(r["success"], r["episodes"]) for r in res]).T
            ax.errorbar(x, y, yerr=[y - lo, hi - y], marker="o", ms=4, capsize=3, label=label)
        ax.set_title(f"{placement} placement")
        ax.set_xlabel("humans")
        ax.set_xticks(SIZES)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate (95 % interval over 1000 test cases)")
    axes[0].legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reuse", action="store_true", help="render existing JSON only")
    if not parser.parse_args().reuse:
        evaluate_all()
    text = (ROOT / "docs" / "results.template.md").read_text()
    text = text.replace("{{UNIFORM}}", tables("uniform")).replace("{{DOOR}}", tables("door"))
    for key, made_by in (("METRIC", "metric-results.md"), ("SEEDS", "seeds/summary.md")):
        part = ROOT / "docs" / made_by  # python experiments/metric_models.py, seeds.py
        text = text.replace("{{" + key + "}}", part.read_text() if part.is_file() else "(not run)")
    write_text_atomic(ROOT / "docs" / "results.md", text)
    print(f"wrote {ROOT / 'docs' / 'results.md'} and {plot_success(OUT / 'success.png')}")


if __name__ == "__main__":
    main()
