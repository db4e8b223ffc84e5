"""The ROS 1 node measured through a real roscore, `elevnav ros` and `elevnav ros-sim`:

1. Latency: `--people scan --lockstep` (LaserScan -> detector -> tracker -> Navigator) fed a
   simulated 1600-beam scan and odometry per step by `ros-sim --sense lidar`; the time from
   publishing a step's inputs to receiving the node's decision (published with `cmd_vel`),
   for the paper beep model at 8 people and the metric one at 4.
2. Smoothness: the metric beep model with the true people (`--people cloud`), `ros-sim
   --continuous` driving each command as it comes, without and with the velocity smoother
   (`--linear-accel`, `--angular-accel`: SMOOTHER); the path's RMS jerk, mean turn rate and
   the outcomes, on the same cases.

Writes docs/bench-ros.json. Run on an idle machine: python benchmarks/ros_bench.py [--cases 20]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from elevnav.bench import cpu_model
from elevnav.io import write_text_atomic
from elevnav.ros import roscore

ROOT = Path(__file__).resolve().parents[1]
PAPER = ("models/navformer-beep.zip", 8)
METRIC = ("models/metric/navformer-beep.zip", 4)
SMOOTHER = ["--linear-accel", "0.5", "--angular-accel", "4.0"]
"""A TurtleBot-like limit: 0.26 m/s reached in about half a second, a full turn rate in 0.45 s."""


def run(
    env: dict, tmp: str, model: str, n: int, cases: int, node_args: list[str], sim_args: list[str]
) -> dict:
    """One node and one simulator run; the simulator's JSON."""
    node = subprocess.Popen(
        [sys.executable, "-m", "elevnav", "ros", model, "--lockstep", "--mute", *node_args],
        env=env,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        out = Path(tmp) / "sim.json"
        subprocess.run(
            [
                sys.executable,
                "-m",
                "elevnav",
                "ros-sim",
                model,
                "--humans",
                str(n),
                "--episodes",
                str(cases),
                "--out",
                str(out),
                *sim_args,
            ],
            env=env,
            cwd=ROOT,
            check=True,
            stdout=subprocess.DEVNULL,
        )
        return json.loads(out.read_text())
    finally:
        node.terminate()
        node.wait(timeout=30)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=20)
    args = ap.parse_args()
    out: dict = {
        "cpu": cpu_model(),
        "cases": args.cases,
        "command": f"python benchmarks/ros_bench.py --cases {args.cases}",
    }
    with tempfile.TemporaryDirectory() as tmp, roscore(tmp) as ros:
        env = ros | {"OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        out["latency"] = {}
        for model, n in (PAPER, METRIC):
            data = run(env, tmp, model, n, args.cases, ["--people", "scan"], ["--sense", "lidar"])
            out["latency"][model] = {
                "humans": n,
                "latency_ms": data["latency_ms"],
                "success": data["success"],
            }
            print(
                f"latency {model} @ {n}: {data['latency_ms']}, success {data['success']:.3f}",
                flush=True,
            )
        out["smoothness"] = {"smoother": SMOOTHER}
        model, n = METRIC
        for name, extra in (("without", []), ("with", SMOOTHER)):
            data = run(
                env, tmp, model, n, args.cases, ["--people", "cloud", *extra], ["--continuous"]
            )
            events = [c["event"] for c in data["cases"]]
            row = data["smoothness"] | {
                e: events.count(e) / len(events) for e in ("success", "collision", "timeout")
            }
            out["smoothness"][name] = row
            print(f"smoothness {name} the smoother: {row}", flush=True)
    write_text_atomic(ROOT / "docs/bench-ros.json", json.dumps(out, indent=1) + "\n")
    print("wrote docs/bench-ros.json")


if __name__ == "__main__":
    main()
