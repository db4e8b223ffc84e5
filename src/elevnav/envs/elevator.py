"""The Gymnasium environments: one elevator, and a native batch of them."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from elevnav.config import ConfigError, replace
from elevnav.world.config import WorldConfig, preset
from elevnav.world.dynamics import (
    EVENTS,
    HUMAN_FEATURES,
    TERMS,
    Observation,
    World,
    WorldState,
    episode_end,
    robot_features,
)
from elevnav.world.geometry import N_MOVES
from elevnav.world.scenarios import (
    Scenario,
    ScenarioError,
    parse_scenario,
    random_scenario,
    validate_scenario,
)

__all__ = ["ElevatorEntryEnv", "ElevatorEntryVectorEnv", "make_world_config"]


def make_world_config(
    preset_name: str = "paper", config: WorldConfig | None = None, **overrides: Any
) -> WorldConfig:
    """The world config an environment runs: `config` if given, else the preset, with
    keyword overrides of any WorldConfig field."""
    if config is not None and not isinstance(config, WorldConfig):
        raise ConfigError(
            f"config must be a WorldConfig, got {type(config).__name__} {config!r} "
            f"(a preset's name goes in preset=)"
        )
    if config is not None and preset_name != "paper":
        raise ConfigError(f"give config= or preset= ({preset_name!r}), not both")
    base = config if config is not None else preset(preset_name)
    return replace(base, **overrides) if overrides else base


def _humans_range(humans: int | tuple[int, int] | list[int]) -> tuple[int, int]:
    if isinstance(humans, (int, np.integer)) and not isinstance(humans, bool):
        lo = hi = int(humans)
    elif (
        isinstance(humans, (tuple, list))
        and len(humans) == 2
        and all(isinstance(h, (int, np.integer)) and not isinstance(h, bool) for h in humans)
    ):
        lo, hi = int(humans[0]), int(humans[1])
    else:
        raise ConfigError(f"humans must be an int or a (min, max) pair, got {humans!r}")
    if not 0 <= lo <= hi:
        raise ConfigError(f"humans = {humans!r} must satisfy 0 <= min <= max")
    return lo, hi


def _obs_space(cfg: WorldConfig, n_max: int) -> spaces.Dict:
    # No feature can exceed the farthest the robot can be from anything in one episode.
    bound = np.float32(
        cfg.cabin_width
        + cfg.cabin_depth
        + cfg.hall_depth
        + cfg.time_limit * (cfg.robot_v_pref + cfg.human_max_speed + 1.0)
    )
    return spaces.Dict(
        {
            "robot": spaces.Box(-bound, bound, shape=(len(robot_features(cfg)),), dtype=np.float32),
            "humans": spaces.Box(
                -bound, bound, shape=(n_max, len(HUMAN_FEATURES)), dtype=np.float32
            ),
            "mask": spaces.MultiBinary(n_max),
        }
    )


class _Episodes:
    """What the single and the vector env share: config, world, and how an episode starts."""

    def __init__(self, humans, beep, preset_name, n_max, config, overrides):
        self.cfg = make_world_config(preset_name, config, **overrides)
        self.preset = preset_name if config is None else None
        self.humans = _humans_range(self.cfg.crowd if humans is None else humans)
        # At least one row, so an empty cabin still has a well-formed observation space.
        if n_max is not None and (
            not isinstance(n_max, (int, np.integer)) or isinstance(n_max, bool)
        ):
            raise ConfigError(f"n_max = {n_max!r} must be an int")
        self.n_max = max(1, self.humans[1]) if n_max is None else int(n_max)
        if self.n_max < max(1, self.humans[1]):
            raise ConfigError(f"n_max = {n_max} is below the largest crowd {self.humans[1]}")
        if not isinstance(beep, (bool, np.bool_)):
            raise ConfigError(f"beep = {beep!r} must be True or False")
        self.n_actions = 2 * N_MOVES if beep else N_MOVES
        self.world = World(self.cfg)

    def scenario(self, rng: np.random.Generator, options: dict[str, Any] | None) -> Scenario:
        """The next episode's scenario: `options["scenario"]` if given, else random with
        `options["humans"]` humans or a crowd size drawn from the env's range."""
        options = options or {}
        unknown = sorted(set(options) - {"scenario", "humans", "reset_mask"})
        if unknown:
            raise ValueError(f"unknown reset option {unknown[0]!r}; use 'scenario' or 'humans'")
        sc = options.get("scenario")
        if sc is not None:
            if isinstance(sc, Scenario):
                validate_scenario(sc, self.cfg, self.preset)
            else:
                sc = parse_scenario(sc, self.cfg, self.preset)
            if len(sc.humans) > self.n_max:
                raise ScenarioError(
                    f"scenario has {len(sc.humans)} humans, the env holds n_max = {self.n_max}"
                )
            return sc
        n = options.get("humans")
        if n is None:
            lo, hi = self.humans
            n = int(rng.integers(lo, hi + 1))
        elif not (isinstance(n, (int, np.integer)) and 0 <= n <= self.n_max):
            raise ValueError(f"options['humans'] = {n!r} must be an int in [0, {self.n_max}]")
        return random_scenario(self.cfg, int(n), rng)


class ElevatorEntryEnv(gym.Env):
    """## Description
    A holonomic robot stands before an elevator whose cabin holds a crowd of standing people
    and must get in (its whole body past the door line) within the time limit, without touching
    anyone or a wall. With the beep enabled it may also ask the people in its way to step aside
    (the paper's active "clear path" action). Humans are moved by ORCA (RVO2-exact) toward
    their goals, which are where they stand until a beep moves them; they do not see the robot
    unless `robot_visible` is set. With `task="exit"` (`elevnav/ElevatorExit-v0`) the robot
    starts inside among them and must get out (its whole body past the door line, y <= -r).

    ## Action Space
    `Discrete(17)`, or `Discrete(34)` with `beep=True`: action a = move + 17 * beep, where move
    k < 16 drives at v_pref along heading 2 pi k / 16 (k = 4 is straight into the cabin, +y)
    and move 16 stays put.

    ## Observation Space
    A `Dict`, all positions relative to the robot and axes aligned with the cabin:

    | key | shape | content |
    |---|---|---|
    | `robot` | (7,) f32 | d_g = abs(p_y - goal_y), v_x, v_y, v_pref, r, x offset, door half-width |
    | `humans` | (n_max, 7) f32 | p_x, p_y (relative), v_x, v_y, r_i, d_i, r_i + r (zeros: absent) |
    | `mask` | (n_max,) int8 | 1 where a human is present |

    ## Rewards (checked top to bottom; SPEC.md section 1)
    collision -0.25; timeout -2; success 10 + (T - t) * 0.15; stay 0; discomfort (the closest
    gap d_t during the step below 0.2) -0.1 + d_t / 2; otherwise -0.01; and -0.1 more on every
    step that beeps. `info` carries each term, the event, d_t and whether the step beeped.

    ## Starting State
    The robot at rest at `WorldConfig.start` (entry: `robot_start`, (0, -3) in the `paper`
    preset; exit: `exit_start`, by default that point mirrored in the door line), the humans
    standing at random without overlap (`uniform`, `door` or `mixed` placement), or where
    `options["scenario"]` puts them.

    ## Episode End
    terminated: success (centre at y >= r; exit: y <= -r) or collision (with a human or a wall);
    truncated: the time limit, when t reaches T (9 s = 36 steps). A timeout is checked before
    success, as the reward table orders them, so a success on the very last step is a timeout.

    ## Arguments
    `humans` (int or (min, max), drawn per episode; default the world's `crowd`, (5, 8) in
    the paper's, (1, 4) in the `metric` one), `beep` (default True),
    `preset` (`paper` or `metric`), `n_max` (rows of `humans`, default the largest crowd),
    `config` (a WorldConfig replacing the preset), `render_mode` (`rgb_array` or `human`), and
    any WorldConfig field as a keyword (e.g. `placement="door"`, `robot_visible=True`).
    `reset(seed=..., options={"scenario": {...}})` runs an explicit scenario (SPEC.md sec. 5),
    `options={"humans": n}` a random one with n humans.

    ## Version History
    * v0: the initial version.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 4}

    def __init__(
        self,
        humans: int | tuple[int, int] | None = None,
        beep: bool = True,
        preset: str = "paper",
        n_max: int | None = None,
        config: WorldConfig | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self._ep = _Episodes(humans, beep, preset, n_max, config, overrides)
        self.cfg = self._ep.cfg
        self.world = self._ep.world
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(self._ep.n_actions)
        self.observation_space = _obs_space(self.cfg, self._ep.n_max)
        self.state: WorldState | None = None
        self._trail: list[np.ndarray] = []
        self._beeps: list[np.ndarray] = []
        self._ended = False
        self._renderer = None

    def _obs(self) -> dict[str, np.ndarray]:
        obs = self.world.observe(self.state)
        return {"robot": obs.robot[0], "humans": obs.humans[0], "mask": obs.mask[0]}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        sc = self._ep.scenario(self.np_random, options)
        self.state = self.world.initial_state([sc], self._ep.n_max, [self.np_random])
        self._trail = [self.state.robot_pos[0].copy()]
        self._beeps = []
        self._ended = False
        if self.render_mode == "human":
            self.render()
        return self._obs(), {"scenario": sc}

    def step(self, action):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError(
                "the episode has ended (terminated or truncated): call reset() before step()"
            )
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        before = self.state.robot_pos[0].copy()
        self.state, out = self.world.step(self.state, np.array([action]))
        if out.beeped[0]:
            self._beeps.append(before)
        self._trail.append(self.state.robot_pos[0].copy())
        terminated, truncated = episode_end(out.event[0])
        self._ended = bool(terminated or truncated)
        if self.render_mode == "human":
            self.render()
        info = {
            "event": EVENTS[int(out.event[0])],
            "reward_terms": {name: float(out.terms[0, j]) for j, name in enumerate(TERMS)},
            "d_t": float(out.d_t[0]),
            "beeped": bool(out.beeped[0]),
        }
        return self._obs(), float(out.reward[0]), bool(terminated), bool(truncated), info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make()")
            return None
        if self.state is None:
            raise RuntimeError("call reset() before render()")
        from elevnav.viz.frames import FrameRenderer

        if self._renderer is None:
            self._renderer = FrameRenderer(self.cfg, interactive=self.render_mode == "human")
        frame = self._renderer.draw(
            self.state.take(slice(0, 1)),
            np.array(self._trail),
            np.array(self._beeps).reshape(-1, 2),
        )
        return frame if self.render_mode == "rgb_array" else None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class ElevatorEntryVectorEnv(VectorEnv):
    """`num_envs` elevators stepped by one compiled call (Gymnasium's native vector env).

    Sub-env i draws from its own generator, seeded `seed + i` by `reset(seed=seed)` (or from a
    list of seeds), so its episodes are exactly those of a single `ElevatorEntryEnv` reset with
    that seed. Episodes autoreset on the step after they end (`AutoresetMode.NEXT_STEP`): that
    step returns the new episode's first observation with reward 0. `reset(options=...)` takes
    the single env's options, applied to every sub-env (`scenario` may be a list, one each).
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 4,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        humans: int | tuple[int, int] | None = None,
        beep: bool = True,
        preset: str = "paper",
        n_max: int | None = None,
        config: WorldConfig | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        if (
            not isinstance(num_envs, (int, np.integer))
            or isinstance(num_envs, bool)
            or num_envs < 1
        ):
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self._ep = _Episodes(humans, beep, preset, n_max, config, overrides)
        self.cfg = self._ep.cfg
        self.world = self._ep.world
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.single_action_space = spaces.Discrete(self._ep.n_actions)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.single_observation_space = _obs_space(self.cfg, self._ep.n_max)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.state: WorldState | None = None
        self._rngs: list[np.random.Generator] = []
        self._prev_done = np.zeros(num_envs, dtype=np.bool_)
        self._renderer = None

    @staticmethod
    def _as_dict(obs: Observation) -> dict[str, np.ndarray]:
        return {"robot": obs.robot, "humans": obs.humans, "mask": obs.mask}

    def _start(self, index: np.ndarray, options: dict[str, Any] | None) -> None:
        scenarios = (options or {}).get("scenario")
        if isinstance(scenarios, list) and len(scenarios) != self.num_envs:
            raise ValueError(f"{len(scenarios)} scenarios for {self.num_envs} envs")
        scs = []
        for i in index:
            opts = dict(options or {})
            if isinstance(scenarios, list):
                opts["scenario"] = scenarios[i]
            scs.append(self._ep.scenario(self._rngs[i], opts))
        fresh = self.world.initial_state(scs, self._ep.n_max, [self._rngs[i] for i in index])
        if self.state is None:
            self.state = fresh
        else:
            self.state.put(index, fresh)

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} envs")
        if seed is not None or not self._rngs:
            super().reset(seed=seeds[0])
            self._rngs = [
                seeding.np_random(int(self.np_random.integers(2**62)) if s is None else int(s))[0]
                for s in seeds
            ]
        mask = (options or {}).get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(
                    f"reset_mask must be a bool array of shape ({self.num_envs},), "
                    f"got {mask.dtype} {mask.shape}"
                )
        index = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        if self.state is None and index.size != self.num_envs:
            raise ValueError("the first reset must reset every sub-env")
        self.state = None if index.size == self.num_envs else self.state
        self._start(index, options)
        self._prev_done[index] = False
        return self._as_dict(self.world.observe(self.state)), {}

    def step(self, actions):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not self.action_space.contains(
            actions.astype(self.action_space.dtype)
        ):
            raise ValueError(f"actions {actions!r} are not in {self.action_space}")
        done_before = np.flatnonzero(self._prev_done)
        self.state, out = self.world.step(self.state, actions)
        if done_before.size:
            self._start(done_before, None)
        event = out.event
        terminated, truncated = episode_end(event)
        reward = out.reward.copy()
        reward[done_before] = 0.0
        terminated[done_before] = False
        truncated[done_before] = False
        self._prev_done = terminated | truncated
        info = {
            "event": np.array([EVENTS[e] for e in event], dtype=object),
            "d_t": out.d_t,
            "beeped": out.beeped,
            **{f"reward_{name}": out.terms[:, j] for j, name in enumerate(TERMS)},
        }
        info["event"][done_before] = "reset"
        return (self._as_dict(self.world.observe(self.state)), reward, terminated, truncated, info)

    def render(self):
        if self.render_mode is None or self.state is None:
            return None
        from elevnav.viz.frames import FrameRenderer

        if self._renderer is None:
            self._renderer = FrameRenderer(self.cfg, interactive=False)
        empty = np.zeros((0, 2))
        return tuple(
            self._renderer.draw(self.state.take(slice(i, i + 1)), empty, empty)
            for i in range(self.num_envs)
        )

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
