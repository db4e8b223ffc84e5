"""The training config: one dataclass whose defaults are the paper's run (SPEC.md sec. 3)."""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

from elevnav.config import ConfigError, check_types, from_dict, override, parse_value
from elevnav.io import read_text
from elevnav.nets import FUSED, NETWORKS
from elevnav.world.config import WorldConfig, preset
from elevnav.world.geometry import N_MOVES

__all__ = ["TrainConfig", "load_train_config", "VARIANTS", "PAPER", "CONFIGS"]

VARIANTS = ("sarl", "sarl-beep", "navformer", "navformer-beep")
"""The paper's four variants, each config the recipe of its shipped model (models/*.zip)."""
PAPER = tuple(f"paper-{v}" for v in VARIANTS)
"""The paper's schedule of each variant (100 SGD batches per RL episode, its exploration)."""
METRIC = ("metric-navformer-beep", "metric-navformer")
"""The metric world's runs: NavFormer for the unicycle TurtleBot, with and without the beep."""
ROBUST = ("navformer-beep-robust", "metric-navformer-beep-robust")
"""The beep models fine-tuned in randomised crowds with the observed lookahead."""
EXIT = (
    "exit-navformer-beep",
    "metric-exit-navformer-beep",
    "exit-landing-navformer-beep",
    "exit-navformer",
    "metric-exit-navformer",
)
"""The navformer recipes on the exit task (`WorldConfig.task = "exit"`), with and without the
beep."""
CONFIGS = (*VARIANTS, "navformer-beep-need", *PAPER, "cadrl", *METRIC, *ROBUST, *EXIT)
"""Every shipped config: the shipped models' recipes, the paper's schedules, the CADRL
baseline, the metric world's runs, the robust fine-tunings and the exit task's runs."""


SGD_KINDS = ("fused", "fused-fp32", "autograd")


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run reads; a run folder keeps the resolved copy."""

    name: str = "navformer-beep"
    """Experiment name (part of the run folder's name)."""
    network: str = "navformer"
    """Value network: `sarl`, `navformer` or `cadrl`."""
    beep: bool = True
    """34 actions (with the beep) or 17."""
    seed: int = 0
    """Run seed: the network's initial weights, every episode's case, every SGD batch."""
    preset: str = "paper"
    """World preset the `world` table overrides."""
    world: WorldConfig = field(default_factory=WorldConfig)
    """The world (the preset with this table's overrides)."""
    humans_min: int = 5
    """Fewest humans in a training episode."""
    humans_max: int = 8
    """Most humans in a training episode (also the observation's n_max)."""
    il_episodes: int = 3000
    """ORCA demonstrations for imitation learning."""
    il_epochs: int = 50
    """Passes over the demonstrations."""
    il_lr: float = 0.01
    """Imitation learning rate (SGD)."""
    rl_episodes: int = 10000
    """Reinforcement learning episodes."""
    rl_lr: float = 0.001
    """RL learning rate (SGD)."""
    momentum: float = 0.9
    """SGD momentum (CrowdNav)."""
    batch_size: int = 100
    """SGD batch size."""
    grad_clip: float = 0.0
    """Clip each SGD step's gradient norm to this (0: no clipping, as CrowdNav). NavFormer's
    configs set 10: under the paper's SGD (lr 0.01, momentum 0.9) it diverges without it."""
    sgd: str = "fused"
    """How an SGD step runs: `fused` (forward, backward and update in one compiled call,
    the per-human matrix products in bfloat16 with float32 weights; `elevnav.nets.fused`),
    `fused-fp32` (the same, every product float32) or `autograd` (eager PyTorch, float32:
    the reference, 3-5x slower here)."""
    sgd_steps_per_episode: int = 100
    """SGD batches after each RL episode (CrowdNav's train_batches)."""
    capacity: int = 100000
    """Replay memory size (kept from imitation into RL, as CrowdNav does)."""
    target_update: int = 50
    """Episodes between refreshes of the target network."""
    epsilon_start: float = 0.5
    """Exploration rate at the start of RL."""
    epsilon_end: float = 0.1
    """Exploration rate at the end."""
    epsilon_switch: int = 5000
    """With epsilon_decay 0: episodes at epsilon_start before switching to epsilon_end."""
    epsilon_decay: int = 0
    """If > 0: episodes over which epsilon falls linearly (CrowdNav: 4000)."""
    shield: bool = True
    """The value policy's safety shield while training and validating: it never takes an
    action its lookahead predicts to collide while another exists (False: the paper's
    unshielded policy)."""
    beep_gate: bool = False
    """With the beep: allow it, while training and validating, only where the way in is
    blocked now (`ValuePolicy(beep_gate=True)`, E17 in docs/experiments.md); not the paper's."""
    free_beep_price_from: int = 0
    """RL episode from which `world.reward_beep_free` prices the training episodes and the
    validations: before it a beep costs `reward_beep` everywhere (the paper's reward; E20 in
    docs/experiments.md). The best checkpoint and the minutes to quality come from the
    priced validations only. 0: from the start."""
    store_timeouts: bool = False
    """Whether episodes that time out go into the memory (CrowdNav drops them). In RL their
    last step is dropped (the time limit truncates, it does not end the task, and the next
    state is not kept), unless the world has `observe_time`: then the timeout ends the
    episode, its reward the last target. Demonstrations keep their discounted returns to the
    limit (the timeout's reward included)."""
    init_from: str = ""
    """A model file whose network starts the run (fine-tuning; "": fresh weights). Its
    network, inputs and action count must be this config's."""
    lookahead_model: str = "exact"
    """What the value policy's lookahead knows of the crowd while training and validating:
    `exact` (the simulator's hidden state: the paper's) or `observed` (only what a robot sees,
    predicted in the nominal world, as `elevnav.robot.Navigator` decides;
    elevnav.policies.crowd_model)."""
    randomise: tuple[str, ...] = ()
    """Domain randomisation: crowds the run trains in beside the nominal world, each a variant
    of `world` as `key=value` overrides joined by `;` (e.g. `compliance=0.5` or
    `human_motion=social-force;robot_visible=true`). Each RL batch runs in one of the nominal
    world and these, drawn uniformly from the run's seed and the batch's first episode;
    validation case k runs in variant k mod (1 + len(randomise)). The model file keeps the
    nominal world: the one its lookahead predicts."""
    validate_every: int = 1000
    """RL episodes between validations."""
    val_episodes: int = 500
    """Validation cases; 500 give a standard error of about 0.02 on a success rate
    (CrowdNav: 100)."""
    val_seed: int = 0
    """Seed of the validation cases. Not the run's `seed`: as in CrowdNav, every run validates
    on the same fixed cases, so runs of different seeds are compared on the same scenes."""
    val_humans: int = 8
    """Humans in every validation case."""
    num_envs: int = 16
    """Episodes collected in parallel."""
    checkpoint_every: int = 500
    """RL episodes between checkpoints (also at every validation)."""
    threads: int = 2
    """PyTorch threads, and the parts a fused SGD step splits each batch into (computed in
    parallel; the model depends on this number, not on timing)."""

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ConfigError:
            return ConfigError(f"TrainConfig.{name} = {getattr(self, name)!r} {why}")

        check_types(self)
        for name in ("seed", "val_seed"):
            if not 0 <= getattr(self, name) < 2**63:
                raise bad(name, "must be in [0, 2**63)")
        if self.network not in NETWORKS:
            raise bad("network", f"must be one of {', '.join(sorted(NETWORKS))}")
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}", self.name):
            raise bad("name", "must be 1-64 letters, digits, '.', '_' or '-' (a folder name)")
        if not 1 <= self.threads <= 256:
            raise bad("threads", "must be in [1, 256]")
        for name in (
            "batch_size",
            "capacity",
            "num_envs",
            "threads",
            "val_episodes",
            "target_update",
            "validate_every",
            "checkpoint_every",
        ):
            if getattr(self, name) < 1:
                raise bad(name, "must be >= 1")
        for name in (
            "il_episodes",
            "il_epochs",
            "rl_episodes",
            "sgd_steps_per_episode",
            "epsilon_switch",
            "epsilon_decay",
            "free_beep_price_from",
        ):
            if getattr(self, name) < 0:
                raise bad(name, "must be >= 0")
        if self.batch_size > self.capacity:
            raise bad(
                "batch_size",
                f"must be <= capacity = {self.capacity} (a batch is drawn from the replay memory)",
            )
        if self.sgd not in SGD_KINDS:
            raise bad("sgd", f"must be one of {', '.join(SGD_KINDS)}")
        if self.sgd != "autograd" and self.network not in FUSED:
            raise bad("sgd", f"has no fused step for {self.network}: use 'autograd'")
        if self.grad_clip < 0:
            raise bad("grad_clip", "must be >= 0")
        for name in ("il_lr", "rl_lr"):
            if not getattr(self, name) > 0:
                raise bad(name, "must be > 0")
        for name in ("epsilon_start", "epsilon_end", "momentum"):
            if not 0 <= getattr(self, name) <= 1:
                raise bad(name, "must be in [0, 1]")
        if not 0 <= self.humans_min <= self.humans_max:
            raise bad("humans_min", f"must be in [0, humans_max = {self.humans_max}]")
        if self.beep_gate and not self.beep:
            raise bad("beep_gate", "needs beep = true (a gate on the beep)")
        if self.free_beep_price_from > 0 and self.world.reward_beep_free is None:
            raise bad("free_beep_price_from", "needs world.reward_beep_free (a price to start)")
        if 0 < self.rl_episodes <= self.free_beep_price_from:
            raise bad("free_beep_price_from", f"must be below rl_episodes = {self.rl_episodes}")
        if not 0 <= self.val_humans <= self.humans_max:
            raise bad("val_humans", f"must be in [0, humans_max = {self.humans_max}]")
        if self.lookahead_model not in ("exact", "observed"):
            raise bad("lookahead_model", "must be 'exact' or 'observed'")
        self.variants(0)  # each randomised crowd must be a valid world of the same robot

    def variants(self, episode: int) -> list[WorldConfig]:
        """The worlds RL episode `episode` may train in: the nominal (`world_at(episode)`),
        then each of `randomise` applied to it."""
        nominal = self.world_at(episode)
        out = [nominal]
        for k, entry in enumerate(self.randomise):
            try:
                variant = override(nominal, [a.strip() for a in entry.split(";") if a.strip()])
            except ConfigError as err:
                raise ConfigError(f"TrainConfig.randomise[{k}] = {entry!r}: {err}") from None
            for name in ("kinematics", "observe_time", "unicycle_step", "time_step", "gamma"):
                if getattr(variant, name) != getattr(nominal, name):
                    raise ConfigError(
                        f"TrainConfig.randomise[{k}] = {entry!r} changes world.{name}: a "
                        f"randomised crowd must keep the robot, its inputs and its discount"
                    )
            out.append(variant)
        return out

    @property
    def n_actions(self) -> int:
        """17 moves, or 34 with the beep."""
        return 2 * N_MOVES if self.beep else N_MOVES

    def world_at(self, episode: int) -> WorldConfig:
        """The world RL episode `episode` (from 0) trains in: without `reward_beep_free`
        before `free_beep_price_from`."""
        if episode < self.free_beep_price_from:
            return replace(self.world, reward_beep_free=None)
        return self.world

    def epsilon(self, episode: int) -> float:
        """Exploration rate of RL episode `episode`."""
        if self.epsilon_decay > 0:
            frac = min(1.0, episode / self.epsilon_decay)
            return self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)
        return self.epsilon_start if episode < self.epsilon_switch else self.epsilon_end


def _config_path(name_or_path: str) -> Path:
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    if name_or_path in CONFIGS:
        return Path(str(resources.files("elevnav.configs") / f"{name_or_path}.toml"))
    raise ConfigError(f"no config {name_or_path!r}: give a .toml file or one of {CONFIGS}")


def load_train_config(name_or_path: str, overrides: list[str] | None = None) -> TrainConfig:
    """A TrainConfig from a TOML file (or a shipped variant's name), with `key=value`
    overrides; the `world` table overrides the named preset."""
    path = _config_path(name_or_path)
    try:
        data = tomllib.loads(read_text(path, "config"))
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path} is not valid TOML: {err}") from None
    except ValueError as err:  # unreadable, or not UTF-8
        raise ConfigError(str(err)) from None
    except RecursionError:
        raise ConfigError(f"{path} nests its TOML too deeply to read") from None
    world = data.pop("world", {})
    # A `preset=` override picks the preset the world table (and world.* overrides) apply to.
    for item in overrides or []:
        key, _, text = item.partition("=")
        if key == "preset":
            data["preset"] = parse_value(text)
    base = preset(data.get("preset", "paper"))
    data["world"] = from_dict(WorldConfig, world, base=base, where="world")
    # Unless the file says otherwise, train and validate on the crowd the world is made for.
    lo, hi = data["world"].crowd
    for key, value in (("humans_min", lo), ("humans_max", hi), ("val_humans", hi)):
        data.setdefault(key, value)
    cfg = from_dict(TrainConfig, data, where=path.name)
    return override(cfg, overrides or [])
