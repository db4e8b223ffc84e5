"""Four short training trials by `elevnav sweep` (Ray, one trial per core) against the same
four run one after the other by `elevnav train`: wall-clock of each, the speed-up and Ray's
start-up. Writes docs/bench-sweep.json.

Run: python benchmarks/sweep.py [--out /tmp/bench-sweep]    (about 10 minutes here)

The trials use `sgd = "fused-fp32"`: on a CPU without native bfloat16 (this one: a 2-core
Xeon without AMX-BF16 or AVX512-BF16) MKL emulates the bfloat16 products of `fused`, which
is slower alone (12.2 against 7.9 ms per SARL step) and 3x slower again when two processes
run it at once (32-36 ms each), so two trials at once would measure that, not the sweep.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from elevnav.io import write_text_atomic

ROOT = Path(__file__).resolve().parents[1]
SHORT = [
    "il_episodes=300",
    "il_epochs=5",
    "rl_episodes=640",
    "sgd_steps_per_episode=10",
    "validate_every=320",
    "val_episodes=100",
    "checkpoint_every=320",
    "threads=1",
    "grad_clip=10",
    "sgd=fused-fp32",
]
SEEDS = (0, 1, 2, 3)


def _run(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "elevnav", *args], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _machine() -> str:
    from elevnav.bench import cpu_model
    from elevnav.nets.fused import native_bf16

    return (
        f"{os.cpu_count()} x {cpu_model()}, native bfloat16: {'yes' if native_bf16() else 'no'}; "
        f"Python {sys.version.split()[0]}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="/tmp/bench-sweep")
    parser.add_argument("--config", default="paper-sarl")
    parser.add_argument("--json", default=str(ROOT / "docs" / "bench-sweep.json"))
    args = parser.parse_args()
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    sets = [a for kv in SHORT for a in ("--set", kv)]
    sequential = [
        _run(
            [
                "train",
                args.config,
                "--runs",
                str(out / "sequential"),
                "--quiet",
                *sets,
                "--set",
                f"seed={s}",
            ]
        )
        for s in SEEDS
    ]
    print(
        f"sequential: {' + '.join(f'{t:.0f}' for t in sequential)} = {sum(sequential):.0f} s",
        flush=True,
    )
    sweep_s = _run(
        [
            "sweep",
            args.config,
            "--seeds",
            ",".join(map(str, SEEDS)),
            *sets,
            "--out",
            str(out / "sweep"),
            "--quiet",
        ]
    )
    doc = json.loads((out / "sweep" / "sweep.json").read_text())
    minutes = [t["minutes"] for t in doc["trials"]]
    # Ray's start-up: ray.init in a fresh process, timed the same way the sweep's is.
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "from elevnav.cluster import connect\nwith connect() as s: print(s)",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    report = {
        "machine": _machine(),
        "config": args.config,
        "overrides": SHORT,
        "seeds": list(SEEDS),
        "sequential_s": sequential,
        "sequential_total_s": sum(sequential),
        "sweep_s": sweep_s,
        "speedup": sum(sequential) / sweep_s,
        "sweep_trial_minutes": minutes,
        "ray_start_s": float(probe.stdout.split()[-1]),
    }
    print(
        f"sweep: {sweep_s:.0f} s (trials {', '.join(f'{m * 60:.0f}' for m in minutes)} s "
        f"each); speed-up {report['speedup']:.2f}x; Ray start-up "
        f"{report['ray_start_s']:.1f} s"
    )
    write_text_atomic(Path(args.json), json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
