"""`elevnav bench --train`: what the training schedule costs on this machine.

For each network: RL episodes per second (the epsilon-greedy value policy, `num_envs`
episodes at a time, lookahead and network included), SGD steps per second at batch 100 with
8 humans, the achieved GFLOP/s of that step (matrix FLOPs counted by PyTorch's FlopCounterMode,
forward and backward), one greedy decision's latency (34 actions, 8 humans, one scene, one
thread), and the projected wall-clock of the paper's whole schedule.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from elevnav.config import preset
from elevnav.nets import make_network
from elevnav.policies import ValuePolicy
from elevnav.rollout import run_episodes
from elevnav.train.trainer import ReplayMemory, fit_batches
from elevnav.world.dynamics import World
from elevnav.world.scenarios import random_scenario

__all__ = ["run_train_bench", "format_train_bench"]


def _sgd(net: torch.nn.Module, threads: int, steps: int, seed: int) -> tuple[float, float]:
    torch.set_num_threads(threads)
    g = torch.Generator().manual_seed(seed)
    memory = ReplayMemory(10000, 8)
    rng = np.random.default_rng(seed)
    mask = (rng.random((10000, 8)) < 0.8).astype(np.float32)
    memory.push(rng.normal(size=(10000, 7)), rng.normal(size=(10000, 8, 7)) * mask[..., None],
                mask, rng.normal(size=10000))
    opt = torch.optim.SGD(net.parameters(), lr=1e-3, momentum=0.9)
    batches = torch.randint(10000, (steps, 100), generator=g)
    fit_batches(net, opt, memory, batches[:10])
    with FlopCounterMode(display=False) as counter:
        fit_batches(net, opt, memory, batches[:1])
    flops = counter.get_total_flops()
    t0 = time.perf_counter()
    fit_batches(net, opt, memory, batches)
    rate = steps / (time.perf_counter() - t0)
    return rate, flops * rate / 1e9


def _decision_ms(net: torch.nn.Module, repeats: int = 300) -> float:
    torch.set_num_threads(1)
    world = World(preset("paper"))
    sc = random_scenario(world.cfg, 8, np.random.default_rng(0))
    state = world.initial_state([sc], 8, [np.random.default_rng(0)])
    policy = ValuePolicy(net.eval(), 34, world.cfg.discount)
    for _ in range(50):
        policy.act(world, state)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats):
            policy.act(world, state)
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best * 1e3


def run_train_bench(networks: tuple[str, ...] = ("sarl", "navformer"), episodes: int = 64,
                    sgd_steps: int = 300, threads: int = 2, num_envs: int = 16,
                    seed: int = 0) -> dict[str, Any]:
    """Measure every figure for each network; returns {"results": [...]}."""
    world = World(preset("paper"))
    results = []
    for name in networks:
        torch.manual_seed(seed)
        net = make_network(name)
        torch.set_num_threads(threads)
        policy = ValuePolicy(net.eval(), 34, world.cfg.discount, epsilon=0.1)
        run_episodes(world, policy, range(num_envs), seed, "train", (5, 8), 8, num_envs)
        t0 = time.perf_counter()
        eps = run_episodes(world, policy, range(episodes), seed, "train", (5, 8), 8, num_envs)
        ep_rate = episodes / (time.perf_counter() - t0)
        steps = sum(e.steps for e in eps)
        sgd_rate, gflops = _sgd(net.train(), threads, sgd_steps, seed)
        decision = _decision_ms(net)
        schedule_min = (10000 * 100 / sgd_rate + 10000 / ep_rate) / 60
        results.append({
            "network": name, "rl_episodes_per_s": ep_rate, "rl_steps_per_s": steps / (
                episodes / ep_rate), "sgd_steps_per_s": sgd_rate, "sgd_gflops": gflops,
            "decision_ms": decision, "projected_rl_minutes": schedule_min,
        })
    return {"threads": threads, "num_envs": num_envs, "seed": seed, "results": results}


def format_train_bench(report: dict[str, Any]) -> str:
    """The training bench as a text table."""
    lines = [f"threads {report['threads']}, {report['num_envs']} parallel episodes, 34 "
             f"actions, 5-8 humans, batch 100, seed {report['seed']}",
             f"{'network':10s} {'RL eps/s':>9s} {'RL steps/s':>10s} {'SGD steps/s':>11s} "
             f"{'SGD GFLOP/s':>11s} {'decision ms':>11s} {'RL schedule min':>15s}"]
    for r in report["results"]:
        lines.append(f"{r['network']:10s} {r['rl_episodes_per_s']:9.1f} "
                     f"{r['rl_steps_per_s']:10.0f} {r['sgd_steps_per_s']:11.0f} "
                     f"{r['sgd_gflops']:11.1f} {r['decision_ms']:11.3f} "
                     f"{r['projected_rl_minutes']:15.1f}")
    return "\n".join(lines)
