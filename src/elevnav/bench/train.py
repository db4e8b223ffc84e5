"""`elevnav bench --train`: what the training schedule costs on this machine.

For each network: RL episodes per second (the epsilon-greedy value policy, `num_envs`
episodes at a time, lookahead and network included), SGD steps per second at batch 100 with
8 humans for each step kind (fused bfloat16, fused float32, autograd) and their GFLOP/s
(matrix FLOPs counted by PyTorch's FlopCounterMode, forward and backward), one greedy
decision's latency (34 actions, 8 humans, one scene, one thread), the projected
wall-clock of the paper's RL schedule with the fused step, and the shipped recipe's RL
episodes per minute (one episode and the SGD steps after it, as the network's shipped beep
config trains: 10 fused float32 steps; validation and imitation not included): with a
run's episodes to a validation success, its time to that quality on this machine.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from elevnav.nets import make_network
from elevnav.policies import ValuePolicy
from elevnav.rollout import run_episodes
from elevnav.train.config import SGD_KINDS, load_train_config
from elevnav.train.trainer import ReplayMemory, fit_batches, make_optimizer
from elevnav.world.config import preset
from elevnav.world.dynamics import World
from elevnav.world.geometry import N_MOVES
from elevnav.world.scenarios import random_scenario

__all__ = ["run_train_bench", "format_train_bench", "decision_ms"]


def _sgd(name: str, threads: int, steps: int, seed: int) -> dict[str, float]:
    """SGD steps per second of every step kind (TrainConfig.sgd) at batch 100 with all 8
    humans present, and GFLOP/s: the matrix FLOPs of the autograd step on the same batch
    (PyTorch's FlopCounterMode, forward and backward) over each kind's time."""
    torch.set_num_threads(threads)
    g = torch.Generator().manual_seed(seed)
    memory = ReplayMemory(10000, 8)
    rng = np.random.default_rng(seed)
    memory.push(
        rng.normal(size=(10000, 7)),
        rng.normal(size=(10000, 8, 7)),
        np.ones((10000, 8), np.float32),
        rng.normal(size=10000),
    )
    batches = torch.randint(10000, (steps, 100), generator=g)
    torch.manual_seed(seed)
    net = make_network(name).train()
    opt = make_optimizer("autograd", net, 1e-3, 0.9)
    with FlopCounterMode(display=False) as counter:
        fit_batches(net, opt, memory, batches[:1])
    flops = counter.get_total_flops()
    out: dict[str, float] = {"sgd_gflop_per_step": flops / 1e9}
    for kind in SGD_KINDS:
        torch.manual_seed(seed)
        net = make_network(name).train()
        opt = make_optimizer(kind, net, 1e-3, 0.9, threads)
        n = steps if kind != "autograd" else max(20, steps // 4)
        fit_batches(net, opt, memory, batches[:10])
        t0 = time.perf_counter()
        fit_batches(net, opt, memory, batches[:n])
        rate = n / (time.perf_counter() - t0)
        out[f"sgd_steps_per_s[{kind}]"] = rate
        out[f"sgd_gflops[{kind}]"] = flops * rate / 1e9
    return out


def decision_ms(policy: ValuePolicy, world: World, humans: int = 8, repeats: int = 300) -> float:
    """The best mean time (ms, one thread) of one decision of `policy`: one scene of `humans`
    humans (seed 0), its lookahead and the values of every action."""
    torch.set_num_threads(1)
    sc = random_scenario(world.cfg, humans, np.random.default_rng(0))
    state = world.initial_state([sc], humans, [np.random.default_rng(0)])
    for _ in range(min(50, repeats)):  # compiles and warms up
        policy.act(world, state)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats):
            policy.act(world, state)
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best * 1e3


def run_train_bench(
    networks: tuple[str, ...] = ("sarl", "navformer"),
    episodes: int = 64,
    sgd_steps: int = 300,
    threads: int = 2,
    num_envs: int = 16,
    seed: int = 0,
) -> dict[str, Any]:
    """Measure every figure for each network; returns {"results": [...]}."""
    world = World(preset("paper"))
    results = []
    for name in networks:
        torch.manual_seed(seed)
        net = make_network(name)
        torch.set_num_threads(threads)
        policy = ValuePolicy(net.eval(), 2 * N_MOVES, world.cfg.discount, epsilon=0.1)
        run_episodes(world, policy, range(num_envs), seed, "train", (5, 8), 8, num_envs)
        t0 = time.perf_counter()
        eps = run_episodes(world, policy, range(episodes), seed, "train", (5, 8), 8, num_envs)
        ep_rate = episodes / (time.perf_counter() - t0)
        steps = sum(e.steps for e in eps)
        sgd = _sgd(name, threads, sgd_steps, seed)
        decision = decision_ms(ValuePolicy(net.eval(), 2 * N_MOVES, world.cfg.discount), world)
        schedule_min = (10000 * 100 / sgd["sgd_steps_per_s[fused]"] + 10000 / ep_rate) / 60
        # The shipped recipe's SGD steps (their kind and number) after each RL episode.
        shipped = load_train_config(f"{name}-beep")
        sgd_rate = sgd[f"sgd_steps_per_s[{shipped.sgd}]"]
        recipe = 60 / (shipped.sgd_steps_per_episode / sgd_rate + 1 / ep_rate)
        results.append(
            {
                "network": name,
                "rl_episodes_per_s": ep_rate,
                "rl_steps_per_s": steps / (episodes / ep_rate),
                **sgd,
                "decision_ms": decision,
                "projected_rl_minutes": schedule_min,
                "recipe_rl_episodes_per_min": recipe,
            }
        )
    return {"threads": threads, "num_envs": num_envs, "seed": seed, "results": results}


def format_train_bench(report: dict[str, Any]) -> str:
    """The training bench as a text table."""
    lines = [
        f"threads {report['threads']}, {report['num_envs']} parallel episodes, 34 "
        f"actions, 5-8 humans (SGD: all 8), batch 100, seed {report['seed']}",
        f"{'network':10s} {'RL eps/s':>9s} {'RL steps/s':>10s} {'decision ms':>11s} "
        f"{'RL schedule min':>15s} {'recipe eps/min':>14s}",
    ]
    for r in report["results"]:
        lines.append(
            f"{r['network']:10s} {r['rl_episodes_per_s']:9.1f} "
            f"{r['rl_steps_per_s']:10.0f} {r['decision_ms']:11.3f} "
            f"{r['projected_rl_minutes']:15.1f} {r['recipe_rl_episodes_per_min']:14.0f}"
        )
    lines.append(
        f"{'SGD step':20s} {'GFLOP/step':>10s} {'steps/s':>8s} {'ms/step':>8s} {'GFLOP/s':>8s}"
    )
    for r in report["results"]:
        for kind in SGD_KINDS:
            rate = r[f"sgd_steps_per_s[{kind}]"]
            lines.append(
                f"{r['network'] + ' ' + kind:20s} {r['sgd_gflop_per_step']:10.3f} "
                f"{rate:8.0f} {1e3 / rate:8.2f} {r[f'sgd_gflops[{kind}]']:8.1f}"
            )
    return "\n".join(lines)
