"""`elevnav bench`: the world's speed, each figure beside a reference loop driving pyrvo.

Measured, in one process and one thread (OMP_NUM_THREADS=1 for pyrvo's OpenMP loop):

- ORCA agent-steps per second for B = 1, 64, 1024 scenes of 9 agents with the cabin walls,
  for a standing crowd (the env's usual case) and for agents that all move at random:
  `compute_velocities` against RVO2 through pyrvo, one simulator per scene, reused, with each
  agent's position, velocity and preferred velocity set every step.
- Environment steps per second, single (`ElevatorEntryEnv.step`) and batched
  (`World.step` on 64 scenes), against a Python step that does the same work per scene: the
  crowd through pyrvo, then the robot's move, closest approach and reward in Python.
- Lookahead decisions per second (34 actions, 8 humans, one scene per decision) against the
  CrowdNav way: that Python step once for every candidate action.

Every figure is the best of `repeats` timed runs after a warm-up.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from elevnav.world.config import WorldConfig, preset
from elevnav.world.dynamics import World
from elevnav.world.geometry import N_MOVES, STAY, human_walls
from elevnav.world.orca import build_obstacles, compute_velocities
from elevnav.world.reach import ways_blocked
from elevnav.world.scenarios import Scenario, random_scenario

__all__ = ["run_bench", "format_bench", "step_aside_times"]


def _best_rate(fn: Callable[[], int], repeats: int, min_time: float) -> float:
    """Work units per second of `fn` (which returns the units it did), best of `repeats`."""
    fn()
    best = 0.0
    for _ in range(repeats):
        units = 0
        t0 = time.perf_counter()
        while True:
            units += fn()
            elapsed = time.perf_counter() - t0
            if elapsed >= min_time:
                break
        best = max(best, units / elapsed)
    return best


def _crowd(cfg: WorldConfig, n_scenes: int, n_humans: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack([random_scenario(cfg, n_humans, rng).humans for _ in range(n_scenes)])


class _ReferenceStep:
    """Part of World.step as a CrowdNav-style Python loop over pyrvo: ORCA for the humans, the
    robot's move, its closest approach to each human and the collision, success, discomfort
    and step rewards. It has no walls for the robot, no time bonus, timeout, stay or beep
    terms and no beep response, so it undercounts the work of the full step."""

    def __init__(self, cfg: WorldConfig, n_scenes: int, n_humans: int):
        from elevnav.bench.pyrvo import PyrvoScenes

        self.cfg = cfg
        radii = np.full((n_scenes, n_humans), cfg.human_radius + cfg.safety_space / 2)
        speeds = np.full((n_scenes, n_humans), cfg.human_max_speed)
        self.sims = PyrvoScenes(n_scenes, n_humans, human_walls(cfg), cfg.orca, radii, speeds)

    def __call__(self, hp, hv, hg, rp, v):
        cfg = self.cfg
        dt = cfg.time_step
        pref = (hg - hp) / dt
        norm = np.linalg.norm(pref, axis=-1, keepdims=True)
        scale = cfg.human_max_speed / np.maximum(norm, 1e-12)
        pref = np.where(norm > cfg.human_max_speed, pref * scale, pref)
        nv = self.sims.compute_velocities(hp, hv, pref).astype(np.float64)
        nhp = hp + nv * dt
        rewards = []
        for b in range(hp.shape[0]):
            nrp = rp[b] + v * dt
            d_t = np.inf
            for i in range(hp.shape[1]):
                d0 = hp[b, i] - rp[b]
                e = (nhp[b, i] - nrp) - d0
                ee = float(e @ e)
                s = 0.0 if ee == 0 else min(1.0, max(0.0, -float(d0 @ e) / ee))
                gap = float(np.hypot(*(d0 + s * e))) - cfg.human_radius - cfg.robot_radius
                d_t = min(d_t, gap)
            if d_t < 0:
                rewards.append(cfg.reward_collision)
            elif nrp[1] >= cfg.goal_y:
                rewards.append(cfg.reward_success)
            elif d_t < cfg.discomfort_dist:
                rewards.append(cfg.discomfort_base + d_t * cfg.discomfort_slope)
            else:
                rewards.append(cfg.reward_step)
        return nhp, nv, rewards


def run_bench(
    repeats: int = 3, min_time: float = 0.3, reference: bool = True, seed: int = 0
) -> dict[str, Any]:
    """Run every benchmark; returns {"machine": ..., "results": [{name, ours, reference,
    ratio, unit}]} (reference and ratio None when `reference` is False)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import elevnav.envs.elevator as elevator

    cfg = preset("paper")
    results: list[dict[str, Any]] = []

    def record(name: str, unit: str, ours: float, ref: float | None) -> None:
        results.append(
            {
                "name": name,
                "unit": unit,
                "ours": ours,
                "reference": ref,
                "ratio": None if ref is None else ours / ref,
            }
        )

    # ORCA: 9 agents (8 humans and a visible robot) in the cabin.
    walls = human_walls(cfg)
    obst = build_obstacles(walls)
    params = cfg.orca
    rng = np.random.default_rng(seed)
    n_agents = 9
    for b in (1, 64, 1024):
        pos = np.concatenate([_crowd(cfg, b, 8, seed + b), np.tile([[[0.0, -3.0]]], (b, 1, 1))], 1)
        radii = np.full((b, n_agents), cfg.human_radius + cfg.safety_space / 2)
        speeds = np.full((b, n_agents), cfg.human_max_speed)
        # `standing`: the env's usual crowd, humans at rest at their goals and the robot
        # driving in; `moving`: every agent with a random velocity and preferred velocity.
        standing = np.zeros(pos.shape)
        standing[:, -1] = (0.0, 1.0)
        workloads = {
            "standing": (standing, standing),
            "moving": (rng.normal(0.0, 0.3, pos.shape), rng.normal(0.0, 0.5, pos.shape)),
        }
        sims = None
        if reference:
            from elevnav.bench.pyrvo import PyrvoScenes

            sims = PyrvoScenes(b, n_agents, walls, params, radii, speeds)
        for label, (vel, pref) in workloads.items():

            def ours_run(pos=pos, vel=vel, pref=pref, radii=radii, speeds=speeds, b=b) -> int:
                compute_velocities(pos, vel, pref, radii, speeds, None, obst, params)
                return b * n_agents

            def ref_run(sims=sims, pos=pos, vel=vel, pref=pref, b=b) -> int:
                sims.compute_velocities(pos, vel, pref)
                return b * n_agents

            ours = _best_rate(ours_run, repeats, min_time)
            ref = None if sims is None else _best_rate(ref_run, repeats, min_time)
            record(
                f"orca agent-steps/s, B={b}, 9 agents, walls, {label}", "agent-steps/s", ours, ref
            )

    # Environment steps.
    env = elevator.ElevatorEntryEnv(humans=8, beep=True)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, 2 * N_MOVES, 4096)
    counter = {"k": 0}

    def env_steps() -> int:
        for _ in range(64):
            a = int(actions[counter["k"] % 4096])
            counter["k"] += 1
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return 64

    world = World(cfg)
    batch = 64
    scs = [random_scenario(cfg, 8, np.random.default_rng(seed + i)) for i in range(batch)]
    state = world.initial_state(scs, 8, [np.random.default_rng(i) for i in range(batch)])
    batch_actions = actions[:batch]
    ours_single = _best_rate(env_steps, repeats, min_time)
    ours_batch = _best_rate(lambda: (world.step(state, batch_actions), batch)[1], repeats, min_time)
    ref_single = ref_batch = ref_look = None
    hp = state.human_pos
    hv = state.human_vel
    hg = state.human_goal
    rp = state.robot_pos
    if reference:
        ref1 = _ReferenceStep(cfg, 1, 8)
        ref_single = _best_rate(
            lambda: (ref1(hp[:1], hv[:1], hg[:1], rp[:1], world.moves[4]), 1)[1], repeats, min_time
        )
        refb = _ReferenceStep(cfg, batch, 8)
        ref_batch = _best_rate(
            lambda: (refb(hp, hv, hg, rp, world.moves[4]), batch)[1], repeats, min_time
        )

        def ref_decision() -> int:
            for a in range(2 * N_MOVES):
                ref1(hp[:1], hv[:1], hg[:1], rp[:1], world.moves[a % N_MOVES])
            return 1

        ref_look = _best_rate(ref_decision, repeats, min_time)
    record("env steps/s, single env", "steps/s", ours_single, ref_single)
    record(f"env steps/s, batched B={batch}", "steps/s", ours_batch, ref_batch)
    one = state.take(slice(0, 1))
    ours_look = _best_rate(lambda: (world.lookahead(one, 2 * N_MOVES), 1)[1], repeats, min_time)
    record("lookahead decisions/s, 34 actions, 8 humans", "decisions/s", ours_look, ref_look)
    humans, mask, robots = state.human_pos, state.mask, state.robot_pos
    fills = _best_rate(
        lambda: (ways_blocked(cfg, humans, mask, robots), batch)[1], repeats, min_time
    )
    record(f"way-blocked flood fills/s, B={batch}, 8 humans", "scenes/s", fills, None)
    return {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "threads": "single (numba kernels unthreaded; OMP_NUM_THREADS="
            + os.environ.get("OMP_NUM_THREADS", "")
            + ")",
            "python": platform.python_version(),
        },
        "seed": seed,
        "results": results,
    }


def format_bench(report: dict[str, Any]) -> str:
    """The bench report as an aligned text table."""
    lines = [
        f"machine: {report['machine']['platform']}, {report['machine']['cpus']} cpus, "
        f"{report['machine']['threads']}, seed {report['seed']}"
    ]
    lines.append(f"{'benchmark':58s} {'elevnav':>14s} {'pyrvo loop':>14s} {'ratio':>8s}")
    for r in report["results"]:
        ref = "-" if r["reference"] is None else f"{r['reference']:14,.0f}"
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:7.1f}x"
        lines.append(f"{r['name']:58s} {r['ours']:14,.0f} {ref:>14s} {ratio:>8s}")
    return "\n".join(lines)


def step_aside_times(world: World, x0: float) -> tuple[float | None, float | None, list[float]]:
    """A beeped human's step aside: the robot stands at (0, -1.5 r) and beeps once at a human
    standing at (x0, 2 r), r the human radius (1 in the paper's world); (seconds until its
    body leaves the robot's corridor, seconds until it reaches its new goal, its |x| after
    each step)."""
    cfg = world.cfg
    r = cfg.human_radius
    sc = Scenario(np.array([[x0, 2.0 * r]]), np.array([0.0, -1.5 * r]))
    state = world.initial_state([sc], 1, [np.random.default_rng(0)])
    reach = cfg.human_radius + cfg.robot_radius
    state, _ = world.step(state, np.array([STAY + N_MOVES]))
    goal = state.human_goal[0, 0].copy()
    xs, cleared, arrived = [], None, None
    for k in range(1, cfg.max_steps):
        x = abs(state.human_pos[0, 0, 0])
        xs.append(x)
        t = k * cfg.time_step
        if cleared is None and x >= reach:
            cleared = t
        if arrived is None and np.hypot(*(state.human_pos[0, 0] - goal)) < 0.05:
            arrived = t
        state.step[:] = 0  # hold the clock: only the human's motion matters here
        state, _ = world.step(state, np.array([STAY]))
    return cleared, arrived, xs
