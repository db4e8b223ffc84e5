"""How long `Navigator.decide` takes: one robot, the model already loaded, one thread.

For each shipped beep model, entry and exit (the paper world at 8 people, the metric world at
4; each deciding by its file's rule: the metric exit model searches three steps deep), a Navigator
on the `.zip` (fused float32 forward) and on its ONNX export (onnxruntime, in a process where
importing PyTorch fails, as on a robot computer without it) drives CASES test cases through
the simulator (`elevnav.robot.sim.robot_inputs` -> decide -> step); every call is timed, from
the inputs to the command (checks, frames, the observed crowd, the lookahead over every
action, the values, the shield). Each runs in its own process with one thread
(OMP/MKL/NUMBA threads = 1) after CASES // 10 untimed warm-up episodes. Prints p50, p90, p99
and the largest time and writes docs/bench-navigator.json. Run it on an idle machine.

`--searched` times rules the files do not record instead (SEARCHED: E27's search a robot can
run) and writes docs/bench-navigator-searched.json.

Run: python benchmarks/navigator_latency.py [--cases 100] [--searched]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODELS: dict[str, tuple[str, int, dict]] = {
    "navformer-beep": ("models/navformer-beep.zip", 8, {}),
    "metric/navformer-beep": ("models/metric/navformer-beep.zip", 4, {}),
    "exit-navformer-beep": ("models/exit-navformer-beep.zip", 8, {}),
    "metric/exit-navformer-beep": ("models/metric/exit-navformer-beep.zip", 4, {}),
}
"""name -> (model file, people, the rule's changes from the file's: `Navigator.load` keywords)."""
SEARCHED = {
    "navformer-beep, 2 deep, beam 4, margin 0.05": (
        "models/navformer-beep.zip",
        8,
        {"lookahead": 2, "beam": 4, "shield_margin": 0.05},
    ),
    "navformer-beep, 3 deep, beam 4, margin 0.05": (
        "models/navformer-beep.zip",
        8,
        {"lookahead": 3, "beam": 4, "shield_margin": 0.05},
    ),
    "metric/navformer-beep, 2 deep, beam 4, margin 0.01": (
        "models/metric/navformer-beep.zip",
        4,
        {"lookahead": 2, "beam": 4, "shield_margin": 0.01},
    ),
}
"""With --searched: rules the files do not record (E27's search a robot can run; E33's one step
deeper)."""

CHILD = """
import json, sys, time
if {block_torch}:
    sys.modules["torch"] = None  # a robot computer without PyTorch
import numpy as np
from elevnav.robot import Navigator
from elevnav.robot.sim import robot_inputs
from elevnav.rollout import episode_rng, episode_scenario
from elevnav.world.dynamics import RUNNING, World

nav = Navigator.load({model!r}, door=(1.3, -2.1, 0.7), **{rule!r})
world = World(nav.cfg)
times = []
for k in range({cases} + {cases} // 10):
    index = {humans} * 1_000_000 + k
    scenario = episode_scenario(0, "test", index, nav.cfg, {humans})
    state = world.initial_state([scenario], {humans}, [episode_rng(0, "test", index)])
    nav.reset()
    while True:
        inputs = robot_inputs(state, 0, nav.door, nav.cfg.time_step)
        start = time.perf_counter()
        cmd = nav.decide(**inputs)
        if k >= {cases} // 10:
            times.append(time.perf_counter() - start)
        state, out = world.step(state, np.array([cmd.action]))
        if out.event[0] != RUNNING:
            break
print(json.dumps({{"torch_imported": sys.modules.get("torch") is not None, "times": times}}))
"""


def run(model: str, humans: int, cases: int, block_torch: bool, rule: dict) -> dict:
    """Time one Navigator in its own single-threaded process."""
    env = os.environ | {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    code = CHILD.format(model=model, humans=humans, cases=cases, block_torch=block_torch, rule=rule)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr)
    data = json.loads(out.stdout.splitlines()[-1])
    ms = sorted(1000 * t for t in data["times"])

    def pct(q: float) -> float:
        return ms[min(len(ms) - 1, int(q * len(ms)))]

    return {
        "decisions": len(ms),
        "p50_ms": pct(0.5),
        "p90_ms": pct(0.9),
        "p99_ms": pct(0.99),
        "max_ms": ms[-1],
        "torch_imported": data["torch_imported"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=100)
    parser.add_argument(
        "--json",
        default=None,
        help="default: docs/bench-navigator.json, "
        "with --searched docs/bench-navigator-searched.json",
    )
    parser.add_argument("--searched", action="store_true", help="time SEARCHED's rules instead")
    args = parser.parse_args()
    name = "bench-navigator-searched.json" if args.searched else "bench-navigator.json"
    args.json = args.json or str(ROOT / "docs" / name)
    from elevnav.bench import cpu_model
    from elevnav.deploy.onnx_model import export_onnx
    from elevnav.io import write_text_atomic

    rows = []
    print("| model | people | file | decisions | p50 (ms) | p90 | p99 | max | PyTorch |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, (model, humans, rule) in (SEARCHED if args.searched else MODELS).items():
            onnx = str(Path(tmp) / f"{name.replace('/', '-')}.onnx")
            export_onnx(ROOT / model, onnx)
            for kind, path, block in (("zip", str(ROOT / model), False), ("onnx", onnx, True)):
                row = {"model": name, "people": humans, "file": kind, "rule": rule}
                row |= run(path, humans, args.cases, block, rule)
                rows.append(row)
                print(
                    f"| {name} | {humans} | {kind} | {row['decisions']} | {row['p50_ms']:.2f} "
                    f"| {row['p90_ms']:.2f} | {row['p99_ms']:.2f} | {row['max_ms']:.2f} "
                    f"| {'yes' if row['torch_imported'] else 'no'} |",
                    flush=True,
                )
    doc = {"cpu": cpu_model(), "threads": 1, "cases": args.cases, "results": rows}
    write_text_atomic(Path(args.json), json.dumps(doc, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
