"""Message in to decision out through ROS 1: a real roscore, `elevnav ros --people scan
--lockstep` (the LaserScan path: detector, tracker, Navigator) and `elevnav ros-sim --sense
lidar` publishing a simulated 1600-beam scan and odometry per step; the time from publishing
a step's inputs to receiving the node's decision (`/elevnav/decision`, published with
`cmd_vel`), for the paper beep model at 8 people and the metric one at 4. Writes
docs/bench-ros.json. Run on an idle machine: python benchmarks/ros_latency.py [--cases 20]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from elevnav.bench import cpu_model
from elevnav.io import write_text_atomic

ROOT = Path(__file__).resolve().parents[1]
MODELS = {
    "navformer-beep": ("models/navformer-beep.zip", 8),
    "metric/navformer-beep": ("models/metric/navformer-beep.zip", 4),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=20)
    args = ap.parse_args()
    out: dict = {
        "cpu": cpu_model(),
        "cases": args.cases,
        "command": f"python benchmarks/ros_latency.py --cases {args.cases}",
    }
    with tempfile.TemporaryDirectory() as tmp:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        env = dict(
            os.environ,
            ROS_HOME=tmp,
            ROS_IP="127.0.0.1",
            ROS_MASTER_URI=f"http://127.0.0.1:{port}",
            OMP_NUM_THREADS="1",
            NUMBA_NUM_THREADS="1",
            MKL_NUM_THREADS="1",
        )
        core = subprocess.Popen(
            ["roscore", "-p", str(port)],
            env=env,
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            time.sleep(3)
            for name, (model, n) in MODELS.items():
                node = subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "elevnav",
                        "ros",
                        model,
                        "--people",
                        "scan",
                        "--lockstep",
                        "--mute",
                    ],
                    env=env,
                    cwd=ROOT,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
                res = Path(tmp) / "sim.json"
                subprocess.run(
                    [
                        sys.executable,
                        "-m",
                        "elevnav",
                        "ros-sim",
                        model,
                        "--sense",
                        "lidar",
                        "--humans",
                        str(n),
                        "--episodes",
                        str(args.cases),
                        "--out",
                        str(res),
                    ],
                    env=env,
                    cwd=ROOT,
                    check=True,
                    stdout=subprocess.DEVNULL,
                )
                node.terminate()
                node.wait(timeout=30)
                data = json.loads(res.read_text())
                out[name] = {
                    "humans": n,
                    "latency_ms": data["latency_ms"],
                    "success": data["success"],
                }
                print(f"{name} @ {n}: {data['latency_ms']}, success {data['success']:.3f}")
        finally:
            os.killpg(core.pid, 15)
            core.wait(timeout=30)
    write_text_atomic(ROOT / "docs/bench-ros.json", json.dumps(out, indent=1) + "\n")
    print("wrote docs/bench-ros.json")


if __name__ == "__main__":
    main()
