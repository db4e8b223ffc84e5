"""Write docs/results.md: Tables I and II for the baselines and the shipped models, beside
the paper's numbers, with the uniform and the door placement.

Run: python benchmarks/results.py            (evaluates everything: about 20 minutes here)
     python benchmarks/results.py --reuse     (re-renders from docs/results/*.json)
Every JSON comes from `elevnav evaluate POLICY [--set placement=door] --json OUT` (seed 0,
1000 test cases per crowd size 5-8).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results"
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
# The paper's Tables I and II (6, 7, 8 humans): success, timeout, time, collision, reward.
PAPER = {
    "ORCA": [
        (0.58, 0.42, 6.24, 0.00, 2.9195),
        (0.37, 0.63, 6.78, 0.00, 1.4607),
        (0.26, 0.74, 6.98, 0.00, 0.7264),
    ],
    "SARL": [
        (0.84, 0.14, 4.78, 0.02, 5.5359),
        (0.66, 0.30, 4.95, 0.04, 4.6234),
        (0.69, 0.26, 4.93, 0.05, 4.3443),
    ],
    "NavFormer (w/ beep)": [
        (0.99, 0.00, 4.64, 0.01, 6.7040),
        (1.00, 0.00, 4.63, 0.00, 6.6787),
        (0.84, 0.14, 5.30, 0.02, 4.9035),
    ],
}


def _json(policy: str, placement: str) -> Path:
    full = "-full" if Path(policy).parent.name == "full" else ""
    return OUT / f"{Path(policy).stem}{full}-{placement}.json"


def evaluate_all() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for placement in ("uniform", "door"):
        for policy in POLICIES.values():
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "elevnav",
                    "evaluate",
                    policy,
                    "--set",
                    f"placement={placement}",
                    "--json",
                    str(_json(policy, placement)),
                    "--quiet",
                ],
                check=True,
                cwd=ROOT,
                stdout=subprocess.DEVNULL,
            )


def table(placement: str) -> str:
    lines = [
        "| method | "
        + " | ".join(
            f"{n} humans: success / collision / timeout / time (s) / reward / beeps"
            for n in (5, 6, 7, 8)
        )
        + " |",
        "|---|" + "---|" * 4,
    ]
    for label, policy in POLICIES.items():
        res = json.loads(_json(policy, placement).read_text())["results"]
        cells = [
            f"{r['success']:.2f} / {r['collision']:.2f} / {r['timeout']:.2f} / "
            f"{r['time']:.2f} / {r['reward']:.2f} / {r['beeps']:.2f}"
            for r in res
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
        if placement == "uniform" and label in PAPER:
            paper = ["-"] + [
                f"{s:.2f} / {c:.2f} / {t:.2f} / {tm:.2f} / {rw:.2f} / -"
                for s, t, tm, c, rw in PAPER[label]
            ]
            lines.append(f"| *paper: {label}* | " + " | ".join(paper) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reuse", action="store_true", help="render existing JSON only")
    if not parser.parse_args().reuse:
        evaluate_all()
    text = (ROOT / "docs" / "results.template.md").read_text()
    text = text.replace("{{UNIFORM}}", table("uniform")).replace("{{DOOR}}", table("door"))
    (ROOT / "docs" / "results.md").write_text(text)
    print(f"wrote {ROOT / 'docs' / 'results.md'}")


if __name__ == "__main__":
    main()
