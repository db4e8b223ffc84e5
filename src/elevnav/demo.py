"""`elevnav demo`: the shipped NavFormer-with-beep model on the default elevator.

It evaluates the model beside ORCA on 100 test cases (`--episodes`), prints the paper's two tables
for them, then finds a case where the beep made the difference (the model succeeds with a
beep where the comparison policy fails) and draws it and animates it, side by side.
"""

from __future__ import annotations

import os
import time
from importlib import resources
from pathlib import Path

from elevnav.evaluation import run_test_cases, summarize, tables_markdown
from elevnav.policies import load_policy_or_baseline
from elevnav.viz.trajectory import animate, draw_cases
from elevnav.world.lidar import lidar_for

__all__ = ["DEMO_EPISODES", "models_dir", "run_demo"]

DEMO_EPISODES = 100
"""Test cases the demo runs: a warm demo takes about 13 s here (README), and 100 cases give
each success rate a standard error of at most 0.05. `elevnav evaluate` is for precise figures."""


def models_dir() -> Path:
    """Where shipped models live: $ELEVNAV_MODELS, else the package's `shipped/` (in a source
    checkout a link to the repository's `models/`; in a wheel, the files themselves)."""
    env = os.environ.get("ELEVNAV_MODELS")
    return Path(env) if env else Path(str(resources.files("elevnav") / "shipped"))


def run_demo(
    model: str | None = None,
    against: str = "orca",
    episodes: int | None = None,
    humans: int | None = None,
    seed: int = 0,
    out: str | Path = "elevnav-demo",
    progress: bool = True,
    preset: str = "paper",
    lidar: bool = False,
) -> dict[str, Path]:
    """Run the demo on `episodes` test cases (default DEMO_EPISODES); returns the files it
    wrote. `lidar`: the figure and animation also draw the robot's lidar scan."""
    episodes = DEMO_EPISODES if episodes is None else episodes
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    shipped = models_dir() if preset == "paper" else models_dir() / preset
    path = Path(model) if model else shipped / "navformer-beep.zip"
    if not path.is_file():
        raise FileNotFoundError(
            f"no model at {path}: train one with `elevnav train navformer-beep` and pass "
            f"--model RUN/best.zip, or set ELEVNAV_MODELS to a folder holding navformer-beep.zip"
        )
    ours, cfg, name = load_policy_or_baseline(str(path))
    other, _, other_name = load_policy_or_baseline(against, cfg)
    humans = cfg.crowd[1] if humans is None else humans
    if progress:
        print(
            f"running {name} and {other_name} on {episodes} test cases with {humans} humans "
            f"(the first run on a machine also compiles the simulator's kernels: about a "
            f"minute; later runs load them from numba's cache)",
            flush=True,
        )
    rows, runs = {}, {}
    for label, policy in ((name, ours), (other_name, other)):
        t0 = time.perf_counter()
        runs[label] = run_test_cases(policy, cfg, humans, episodes, seed)
        if progress:
            print(f"  {label}: {time.perf_counter() - t0:.1f} s", flush=True)
        rows[label] = [summarize(humans, runs[label], cfg)]
    print(f"{episodes} test cases with {humans} humans (seed {seed}):\n")
    print(tables_markdown(rows))
    case = next(
        (
            k
            for k, (a, b) in enumerate(zip(runs[name], runs[other_name]))
            if a.event == "success" and a.beeps > 0 and b.event != "success"
        ),
        None,
    )
    if case is None:
        print("no case among these where the beep made the difference")
        return {}
    shown = {
        label: run_test_cases(policy, cfg, humans, 1, seed, 1, record=True, first=case)[0]
        for label, policy in ((other_name, other), (name, ours))
    }
    print(
        f"a case where the beep made the difference (test case {case}): "
        f"{other_name} {shown[other_name].event}, {name} {shown[name].event} with "
        f"{shown[name].beeps} beeps"
    )
    out = Path(out)
    files = {}
    for kind, draw, file in (
        ("figure", draw_cases, out / "beep-case.png"),
        ("animation", animate, out / "beep-case.gif"),
    ):
        t0 = time.perf_counter()
        files[kind] = draw(file, cfg, shown, lidar=lidar_for(cfg) if lidar else None)
        took = f" ({time.perf_counter() - t0:.1f} s)" if progress else ""
        print(f"wrote the {kind}: {file}{took}")
    return files
