"""Running whole episodes of a policy, many at once, each reproducible from its own seed.

Episode i of a phase draws everything random (its crowd size, its scenario, the humans'
compliance, the policy's exploration) from its own generator, seeded by (seed, phase, i).
So an episode does not depend on which batch slot ran it or on how many ran beside it, and
the phases (imitation demonstrations, RL training, validation, test) never share a case.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from elevnav.policies.base import Policy
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import COLLISION, EVENTS, RUNNING, World, WorldState
from elevnav.world.scenarios import Scenario, random_scenario

__all__ = ["PHASES", "Episode", "episode_scenario", "draw_scenario", "episode_rng", "run_episodes"]

PHASES = {"imitation": 0, "train": 1, "validation": 2, "test": 3, "final": 4}
"""Seed ranges: episode i of phase p is seeded by (seed, PHASES[p], i)."""


def episode_rng(seed: int, phase: str, index: int) -> np.random.Generator:
    """The generator of episode `index` of `phase` under run seed `seed`."""
    return np.random.default_rng(np.random.SeedSequence([seed, PHASES[phase], index]))


def draw_scenario(cfg: WorldConfig, rng: np.random.Generator, humans: tuple[int, int]) -> Scenario:
    """An episode's random scenario, the first draws of its generator: the crowd size from
    `humans` (inclusive), then the crowd."""
    return random_scenario(cfg, int(rng.integers(humans[0], humans[1] + 1)), rng)


def episode_scenario(seed: int, phase: str, index: int, cfg: WorldConfig, humans: int) -> Scenario:
    """The scenario that episode `index` of `phase` under `seed` meets with `humans` humans
    (what `run_episodes` draws for it)."""
    return draw_scenario(cfg, episode_rng(seed, phase, index), (humans, humans))


@dataclass
class Episode:
    """One finished episode: its outcome, per-step rewards and (when recorded) observations."""

    index: int
    scenario: Scenario
    event: str = "running"
    cause: str | None = None
    """For a collision, what caused it (`elevnav.world.dynamics.COLLISION_CAUSES`)."""
    rewards: list[float] = field(default_factory=list)
    beeps: int = 0
    min_gap: float = np.inf
    path_length: float = 0.0
    human_displacement: float = 0.0
    robot: list[np.ndarray] = field(default_factory=list)
    humans: list[np.ndarray] = field(default_factory=list)
    mask: list[np.ndarray] = field(default_factory=list)
    positions: list[np.ndarray] = field(default_factory=list)
    headings: list[float] = field(default_factory=list)
    """The robot's heading at each recorded position (rad from +x)."""
    beeped: list[bool] = field(default_factory=list)
    overrides: list[int] = field(default_factory=list)
    """The steps (from 0) whose best action the shield (or the beep gate) overrode."""

    @property
    def steps(self) -> int:
        """Steps taken."""
        return len(self.rewards)

    def discounted_return(self, discount: float) -> float:
        """sum_t discount**t r_t from the start."""
        return float(np.dot(discount ** np.arange(self.steps), self.rewards))

    def returns(self, discount: float) -> np.ndarray:
        """Monte-Carlo value targets: V_i = sum_{t >= i} discount**(t - i) r_t."""
        out = np.zeros(self.steps)
        acc = 0.0
        for t in range(self.steps - 1, -1, -1):
            acc = self.rewards[t] + discount * acc
            out[t] = acc
        return out


def run_episodes(
    world: World,
    policy: Policy,
    indices: Iterable[int],
    seed: int,
    phase: str,
    humans: tuple[int, int],
    n_max: int,
    num_envs: int = 16,
    record: bool = False,
    scenarios: list[Scenario] | None = None,
    on_episode: Callable[[Episode], None] | None = None,
) -> list[Episode]:
    """Run the episodes `indices` of `phase`, `num_envs` at a time, and return them in order.

    Each episode draws its crowd size from `humans` (inclusive) and a random scenario, or takes
    `scenarios[k]` for the k-th index. `record` keeps each step's observation (before the
    action), whether it beeped, and the robot's and humans' positions (row 0 the robot; one
    more row of positions at the end). `on_episode` is called as each ends.
    """
    indices = list(indices)
    queue = list(range(len(indices)))
    results: list[Episode | None] = [None] * len(indices)
    slots: list[tuple[int, Episode, np.random.Generator] | None] = []
    state: WorldState | None = None

    def start(k: int):
        rng = episode_rng(seed, phase, indices[k])
        sc = scenarios[k] if scenarios is not None else draw_scenario(world.cfg, rng, humans)
        fresh = world.initial_state([sc], n_max, [rng])
        return (k, Episode(index=indices[k], scenario=sc), rng), fresh

    while queue and len(slots) < num_envs:
        slot, fresh = start(queue.pop(0))
        slots.append(slot)
        state = (
            fresh
            if state is None
            else type(fresh)(*(np.concatenate([a, f]) for a, f in zip(state, fresh)))
        )
    if state is None:  # no episodes to run
        return []
    while any(s is not None for s in slots):
        live = [i for i, s in enumerate(slots) if s is not None]
        sub = state.take(np.asarray(live)) if len(live) < len(slots) else state
        rngs = [s[2] for s in slots if s is not None]
        if record:
            obs = world.observe(sub)
        decision = policy.act(world, sub, rngs)
        if np.all(decision.action >= 0):  # discrete moves (a unicycle's are only these)
            nxt, out = world.step(sub, decision.action)
        else:
            nxt, out = world.step_velocity(sub, decision.velocity, decision.beep)
        for j, i in enumerate(live):
            slot = slots[i]
            assert slot is not None
            k, ep, _ = slot
            if record:
                ep.robot.append(obs.robot[j])
                ep.humans.append(obs.humans[j])
                ep.mask.append(obs.mask[j])
                ep.positions.append(np.concatenate([sub.robot_pos[j][None], sub.human_pos[j]]))
                ep.headings.append(float(sub.robot_heading[j]))
                ep.beeped.append(bool(out.beeped[j]))
            if decision.overridden is not None and decision.overridden[j]:
                ep.overrides.append(ep.steps)
            ep.rewards.append(float(out.reward[j]))
            ep.beeps += int(out.beeped[j])
            ep.min_gap = min(ep.min_gap, float(out.d_t[j]))
            ep.path_length += float(np.hypot(*(nxt.robot_pos[j] - sub.robot_pos[j])))
            if out.event[j] == COLLISION:  # before the put: `sub` may be `state` itself
                ep.cause = world.collision_cause(sub, j, decision.velocity[j])
            state.put(i, nxt, j)
            if out.event[j] != RUNNING:
                ep.event = EVENTS[int(out.event[j])]
                m = nxt.mask[j]
                ep.human_displacement = float(
                    np.linalg.norm(nxt.human_pos[j][m] - ep.scenario.humans, axis=1).sum()
                )
                if record:
                    ep.positions.append(np.concatenate([nxt.robot_pos[j][None], nxt.human_pos[j]]))
                    ep.headings.append(float(nxt.robot_heading[j]))
                results[k] = ep
                if on_episode is not None:
                    on_episode(ep)
                slots[i] = None
                if queue:
                    slots[i], fresh = start(queue.pop(0))
                    state.put(i, fresh, 0)
    return [r for r in results if r is not None]
