"""`elevnav demo`: the shipped NavFormer-with-beep model on the default elevator.

It evaluates the model beside ORCA on 100 test cases (`--episodes`), prints the paper's two tables
for them, then finds a case where the beep made the difference (the model succeeds with a
beep where the comparison policy fails) and draws it and animates it, side by side.

`elevnav demo --task ride` (`run_ride`) rides the elevator instead: the shipped entry model
gets in, the crowd changes at a scripted floor (`ride`), and the shipped exit model gets out
past the people who stayed, those who got in and, in the paper world, two waiting outside.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np

from elevnav.evaluation import run_test_cases, summarize, tables_markdown
from elevnav.policies import Policy, load_policy_or_baseline
from elevnav.rollout import Episode, run_episodes
from elevnav.viz.trajectory import animate, draw_cases
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import World
from elevnav.world.lidar import lidar_for
from elevnav.world.scenarios import Scenario, ScenarioError, random_scenario

__all__ = ["DEMO_EPISODES", "RIDE_MODELS", "Ride", "models_dir", "run_demo", "ride", "run_ride"]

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


RIDE_MODELS: dict[str, tuple[str, str, int]] = {
    "paper": ("navformer-beep.zip", "exit-navformer-beep.zip", 2),
    "metric": ("metric/navformer-beep.zip", "metric/exit-navformer-beep.zip", 0),
}
"""The shipped (entry, exit) models a ride takes in each world (paths under `models_dir()`),
and how many people wait on the landing at the floor where it gets out (the paper world's
exit model gets out past two as well as without them: E23 in docs/experiments.md)."""
RIDE_TRIES = 100
"""Test cases tried, in order, for one the entry model gets in."""


@dataclass(frozen=True)
class Ride:
    """A whole ride: the way in, the crowd change at the floor, the way out (in `exit_cfg`:
    the exit model's world starting where the entry ended)."""

    entry: Episode
    exit: Episode
    exit_cfg: WorldConfig
    case: int
    left: int
    got_in: int
    waiting: int


def ride(
    entry: Policy,
    entry_cfg: WorldConfig,
    out: Policy,
    exit_cfg: WorldConfig,
    humans: int,
    seed: int = 0,
) -> Ride:
    """Ride once: `entry` gets in on the first test case of `seed` with `humans` people that it
    succeeds in; at the floor each person inside leaves with probability 1/2 and one or two
    others get in, anywhere clear of everyone (fewer where the cabin has no room; the script
    is drawn from a generator seeded by (seed, case)); the robot turns to face the door; then
    `out` gets out from where the entry ended, past them and the `exit_cfg.landing_humans`
    people waiting outside."""
    for case in range(RIDE_TRIES):
        (way_in,) = run_test_cases(entry, entry_cfg, humans, 1, seed, 1, record=True, first=case)
        if way_in.event == "success":
            break
    else:
        raise RuntimeError(f"the entry model got in none of the first {RIDE_TRIES} cases")
    end = np.asarray(way_in.positions[-1])
    inside = end[1:][np.asarray(way_in.mask[0], bool)]
    rng = np.random.default_rng([seed, case])
    stay = rng.random(len(inside)) >= 0.5
    cfg = replace(exit_cfg, exit_start=(float(end[0, 0]), float(end[0, 1])))

    def floor(got_in: int) -> Scenario:
        return random_scenario(cfg, got_in + cfg.landing_humans, rng, standing=inside[stay])

    got_in = int(rng.integers(1, 3))
    while True:  # as many as find room
        try:
            scene = floor(got_in)
            break
        except ScenarioError:
            if got_in == 0:
                raise
            got_in -= 1
    n = len(scene.humans)
    (way_out,) = run_episodes(
        World(cfg), out, [case], seed, "test", (n, n), n, 1, record=True, scenarios=[scene]
    )
    return Ride(way_in, way_out, cfg, case, int((~stay).sum()), got_in, cfg.landing_humans)


def run_ride(
    preset: str = "paper",
    humans: int | None = None,
    seed: int = 0,
    out: str | Path = "elevnav-demo",
    progress: bool = True,
) -> dict[str, Path]:
    """Ride with the shipped models of `preset` (RIDE_MODELS); draws the ride (ride.png) and
    animates it (ride.gif, the way in and then the way out); returns the files written."""
    entry_name, exit_name, waiting = RIDE_MODELS[preset]
    paths = [models_dir() / entry_name, models_dir() / exit_name]
    for path in paths:
        if not path.is_file():
            raise FileNotFoundError(f"no shipped model at {path} (set ELEVNAV_MODELS)")
    (entry, entry_cfg, _), (way_out, exit_cfg, _) = map(load_policy_or_baseline, map(str, paths))
    humans = entry_cfg.crowd[1] if humans is None else humans
    exit_cfg = replace(exit_cfg, landing_humans=waiting)
    r = ride(entry, entry_cfg, way_out, exit_cfg, humans, seed)
    print(
        f"test case {r.case} with {humans} people: in, {r.entry.event} after "
        f"{r.entry.steps * entry_cfg.time_step:.2f} s with {r.entry.beeps} beeps; at the floor "
        f"{r.left} left, {r.got_in} got in, {r.waiting} wait outside; out, {r.exit.event} after "
        f"{r.exit.steps * exit_cfg.time_step:.2f} s with {r.exit.beeps} beeps"
    )
    panels = {
        "1. in": r.entry,
        f"2. out ({r.left} left, {r.got_in} in, {r.waiting} outside)": r.exit,
    }
    out = Path(out)
    t0 = time.perf_counter()
    files = {"figure": draw_cases(out / "ride.png", entry_cfg, panels)}  # one cabin, alike
    files["animation"] = animate(out / "ride.gif", entry_cfg, panels, one_by_one=True)
    if progress:
        print(
            f"wrote {files['figure']} and {files['animation']} ({time.perf_counter() - t0:.1f} s)"
        )
    return files
