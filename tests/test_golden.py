"""Golden files: the first test cases of the baselines per crowd size, bit for bit.

Any change to the world, ORCA, the beep response or the seeding shows up here. After a change
that is meant to move these numbers, rewrite the file and say why in the commit:
    python tests/test_golden.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from elevnav.evaluation import run_test_cases
from elevnav.policies import make_policy
from elevnav.world.config import preset

GOLDEN = Path(__file__).parent / "golden" / "baselines.json"
CASES = 4


# Record -> (baseline, world overrides): the paper's crowd, bit for bit as RVO2 moves it, and
# the default world, whose beeped people step aside (`yield_time_horizon_obst`).
RECORDS = {
    "orca": ("orca", {"yield_time_horizon_obst": None}),
    "orca-beep": ("orca-beep", {"yield_time_horizon_obst": None}),
    "orca-beep, default world": ("orca-beep", {}),
}


def _records() -> dict[str, dict[str, list[dict]]]:
    out: dict[str, dict[str, list[dict]]] = {}
    for key, (name, world) in RECORDS.items():
        cfg = preset("paper", **world)
        out[key] = {}
        for n in (5, 6, 7, 8):
            eps = run_test_cases(make_policy(name), cfg, n, CASES, seed=0, num_envs=CASES)
            out[key][str(n)] = [
                {
                    "event": e.event,
                    "steps": e.steps,
                    "beeps": e.beeps,
                    "rewards": e.rewards,
                    "humans": e.scenario.humans.tolist(),
                }
                for e in eps
            ]
    return out


def test_baselines_match_their_golden_file():
    golden = json.loads(GOLDEN.read_text())
    assert _records() == golden


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps(_records(), indent=1) + "\n")
    sys.stdout.write(f"wrote {GOLDEN}\n")
