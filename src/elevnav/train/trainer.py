"""The trainer every value network and both action spaces share.

It reads top to bottom as the paper's schedule:

1. imitation: `il_episodes` ORCA demonstrations; each state's value target is its discounted
   return; `il_epochs` passes of SGD (lr `il_lr`, momentum, batch `batch_size`, MSE);
2. RL: `rl_episodes` episodes of the epsilon-greedy value policy, `num_envs` at a time; after
   each batch the episodes go into the replay memory (targets r + discount * V_target(s'),
   just r at the last step, computed when stored) and `sgd_steps_per_episode` SGD batches per
   episode follow; the target network is refreshed every `target_update` episodes, the
   policy is validated every `validate_every` episodes on fixed cases and the best is kept.

A run folder `runs/{env}__{name}__{seed}__{time}` holds `config.json`, TensorBoard logs
(`charts/`, `losses/`, `eval/`), `checkpoint.pt` (atomic, every `checkpoint_every`
episodes and at every validation), `best.zip`, `final.zip` and `summary.json`. A resumed run
continues from its checkpoint and ends with the same model as an uninterrupted one.
"""

from __future__ import annotations

import io
import json
import sys
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from elevnav.config import to_dict
from elevnav.envs import ENV_IDS
from elevnav.evaluation.cases import run_validation_cases
from elevnav.evaluation.metrics import summarize
from elevnav.io import (
    DamagedFileError,
    json_text,
    lock_folder,
    seal,
    unseal,
    write_bytes_atomic,
    write_text_atomic,
)
from elevnav.models import save_model
from elevnav.nets import HUMAN_IN, ROBOT_IN, NonFiniteError, first_nonfinite, make_network
from elevnav.nets.fused import FusedSGD, native_bf16
from elevnav.policies import OrcaPolicy, ValuePolicy
from elevnav.rollout import Episode, run_episodes
from elevnav.train.config import TrainConfig
from elevnav.world.config import saved_world
from elevnav.world.dynamics import World

__all__ = ["ReplayMemory", "train", "fit_batches", "make_optimizer", "minutes_to_success"]

QUALITY_LEVELS = ("0.9", "0.95", "0.97")
"""Validation success levels whose first minute `summary.json` keeps (minutes_to_success)."""
VAL_ENVS = 64
"""Validation episodes run in parallel (the numbers do not depend on it)."""


class ReplayMemory:
    """A ring buffer of (robot, humans, mask, value target) rows, as torch tensors."""

    def __init__(self, capacity: int, n_max: int, robot_in: int = ROBOT_IN):
        self.robot = torch.zeros(capacity, robot_in)
        self.humans = torch.zeros(capacity, n_max, HUMAN_IN)
        self.mask = torch.zeros(capacity, n_max)
        self.target = torch.zeros(capacity, 1)
        self.size = 0
        self.next = 0

    def push(
        self, robot: np.ndarray, humans: np.ndarray, mask: np.ndarray, target: np.ndarray
    ) -> None:
        """Append rows, overwriting the oldest when full."""
        cap = self.robot.shape[0]
        for start in range(0, len(target), cap):
            rows = slice(start, min(start + cap, len(target)))
            k = rows.stop - rows.start
            idx = (self.next + torch.arange(k)) % cap
            self.robot[idx] = torch.as_tensor(robot[rows], dtype=torch.float32)
            self.humans[idx] = torch.as_tensor(humans[rows], dtype=torch.float32)
            self.mask[idx] = torch.as_tensor(mask[rows], dtype=torch.float32)
            self.target[idx, 0] = torch.as_tensor(target[rows], dtype=torch.float32)
            self.next = (self.next + k) % cap
            self.size = min(cap, self.size + k)

    def state_dict(self) -> dict[str, Any]:
        """Contents for a checkpoint."""
        return {
            "robot": self.robot[: self.size],
            "humans": self.humans[: self.size],
            "mask": self.mask[: self.size],
            "target": self.target[: self.size],
            "next": self.next,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore from `state_dict`."""
        n = state["target"].shape[0]
        self.robot[:n] = state["robot"]
        self.humans[:n] = state["humans"]
        self.mask[:n] = state["mask"]
        self.target[:n] = state["target"]
        self.size = n
        self.next = int(state["next"])


Optimizer = torch.optim.SGD | FusedSGD


def make_optimizer(
    kind: str, net: torch.nn.Module, lr: float, momentum: float, threads: int = 1
) -> Optimizer:
    """SGD with momentum over `net`'s parameters, of a kind TrainConfig.sgd names; a fused
    step splits each batch over `threads`."""
    if kind in ("fused", "fused-fp32"):
        return FusedSGD(net, lr, momentum, bf16=kind == "fused", threads=threads)
    return torch.optim.SGD(net.parameters(), lr=lr, momentum=momentum)


def fit_batches(
    net: torch.nn.Module,
    opt: Optimizer,
    memory: ReplayMemory,
    batches: torch.Tensor,
    grad_clip: float = 0.0,
    phase: str = "sgd",
    first_step: int = 0,
) -> float:
    """One SGD step (MSE) per row of `batches` (indices into the memory), the gradient's norm
    clipped to `grad_clip` when it is > 0; the mean loss. A non-finite loss, gradient or
    weight raises NonFiniteError naming `phase` and the step (counted from `first_step`)."""
    if isinstance(opt, FusedSGD):
        losses = opt.fit(
            memory.robot, memory.humans, memory.mask, memory.target, batches, grad_clip
        )
        _check_losses(losses, phase, first_step)
        if len(losses) and not bool(torch.isfinite(opt.grad).all()):
            raise NonFiniteError(
                f"{phase}: SGD step {first_step + len(losses) - 1} has a "
                f"non-finite gradient; the run stops and saves nothing new"
            )
        _check_weights(net, phase, first_step + len(losses) - 1)
        return float(losses.mean()) if len(losses) else 0.0
    losses = np.zeros(len(batches))
    params = list(net.parameters())
    for i, idx in enumerate(batches):
        value, _ = net(memory.robot[idx], memory.humans[idx], memory.mask[idx])
        loss = torch.nn.functional.mse_loss(value, memory.target[idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        losses[i] = float(loss.detach())
        _check_losses(losses[i : i + 1], phase, first_step + i)
        bad = first_nonfinite(net, grads=True)
        if bad is not None:
            raise NonFiniteError(
                f"{phase}: SGD step {first_step + i}: {bad}; the run stops and saves nothing new"
            )
        if grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(params, grad_clip)
        opt.step()
    _check_weights(net, phase, first_step + len(batches) - 1)
    return float(losses.mean()) if len(losses) else 0.0


def _check_losses(losses: np.ndarray, phase: str, first_step: int) -> None:
    bad = np.flatnonzero(~np.isfinite(losses))
    if bad.size:
        raise NonFiniteError(
            f"{phase}: SGD step {first_step + int(bad[0])} has a non-finite loss "
            f"({losses[bad[0]]}); the run stops and saves nothing new (lower the learning "
            f"rate or set grad_clip)"
        )


def _check_weights(net: torch.nn.Module, phase: str, step: int) -> None:
    bad = first_nonfinite(net)
    if bad is not None:
        raise NonFiniteError(
            f"{phase}: after SGD step {step}, weight {bad}; the run stops and saves nothing new"
        )


def _stack(episodes: list[Episode], targets: list[np.ndarray]):
    """Memory rows: each episode's first len(target) states with their targets."""
    pairs = [(e, t) for e, t in zip(episodes, targets) if len(t)]
    robot = np.concatenate([np.array(e.robot[: len(t)]) for e, t in pairs])
    humans = np.concatenate([np.array(e.humans[: len(t)]) for e, t in pairs])
    mask = np.concatenate([np.array(e.mask[: len(t)]) for e, t in pairs])
    return robot, humans, mask, np.concatenate([t for _, t in pairs])


def _keep(cfg: TrainConfig, ep: Episode) -> bool:
    return ep.event in ("success", "collision") or (cfg.store_timeouts and ep.event == "timeout")


@torch.no_grad()
def _rl_targets(
    target_net: torch.nn.Module, ep: Episode, discount: float, timeout_ends: bool
) -> np.ndarray:
    """r_i + discount * V_target(s_{i+1}), and r at the last step when the episode ended
    there (success, collision; a timeout too when `timeout_ends`: the robot sees the time
    left). Otherwise a timeout only truncates the episode and its last state after the
    action is not kept, so that step gets no target (it is not stored)."""
    rewards = np.asarray(ep.rewards)
    if ep.steps > 1:
        value, _ = target_net(
            torch.from_numpy(np.array(ep.robot[1:])),
            torch.from_numpy(np.array(ep.humans[1:])),
            torch.from_numpy(np.array(ep.mask[1:])),
        )
        rewards[:-1] += discount * value.numpy()[:, 0].astype(np.float64)
    return rewards[:-1] if ep.event == "timeout" and not timeout_ends else rewards


class _Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr is not None
        self.t0 = time.time()

    def show(self, phase: str, done: int, total: int, extra: str = "") -> None:
        if not self.enabled:
            return
        frac = done / max(1, total)
        bar = "#" * int(30 * frac)
        sys.stderr.write(
            f"\r{phase:10s} [{bar:30s}] {done}/{total} {time.time() - self.t0:7.0f}s {extra}   "
        )
        sys.stderr.flush()
        if done >= total:
            sys.stderr.write("\n")


def _new_run_dir(cfg: TrainConfig, root: Path) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    env = ENV_IDS[cfg.world.task].split("/", 1)[1]  # the task's env, as the run folder's first part
    stem = f"{env}__{cfg.name}__{cfg.seed}__{stamp}"
    path = root / stem
    suffix = 1
    while path.exists():
        suffix += 1
        path = root / f"{stem}-{suffix}"
    return path


def minutes_to_success(history: list[dict[str, Any]], after: int = 0) -> dict[str, float | None]:
    """Per level of QUALITY_LEVELS, the minutes of the first validation after RL episode
    `after` (the price's start: the final reward's validations) whose success reached it;
    None if none did."""
    return {
        level: next(
            (
                v["minutes"]
                for v in history
                if v["episode"] > after and v["success"] >= float(level)
            ),
            None,
        )
        for level in QUALITY_LEVELS
    }


def _validate(policy: ValuePolicy, cfg: TrainConfig, episode: int | None = None) -> dict[str, Any]:
    """Success, collisions, reward, ... on the validation cases in the worlds of RL episode
    `episode` (None: the last; `cfg.variants`: case k in variant k mod their number), the
    lookahead as training's (`cfg.lookahead_model`, predicting the nominal world)."""
    worlds = cfg.variants(cfg.rl_episodes if episode is None else episode)
    _predict(policy, cfg, World(worlds[0]) if cfg.lookahead_model == "observed" else None)
    episodes = [
        ep
        for k, world in enumerate(worlds)
        for ep in run_validation_cases(
            policy,
            world,
            cfg.val_humans,
            cfg.val_episodes,
            cfg.val_seed,
            VAL_ENVS,
            cfg.humans_max,
            first=k,
            every=len(worlds),
        )
    ]
    r = summarize(cfg.val_humans, sorted(episodes, key=lambda ep: ep.index), worlds[0])
    return {
        "success": r.success,
        "collision": r.collision,
        "timeout": r.timeout,
        "reward": r.reward,
        "beeps": r.beeps,
        "time": r.time if np.isfinite(r.time) else None,
    }


def _predict(policy: ValuePolicy, cfg: TrainConfig, nominal: World | None) -> None:
    """Make `policy` look ahead as the run's config says: the simulator's state (`exact`),
    or what a robot observes in the `nominal` world."""
    policy.predict(cfg.lookahead_model, nominal if cfg.lookahead_model == "observed" else None)


def _batch_world(cfg: TrainConfig, first: int) -> int:
    """Which of `cfg.variants(first)` the RL batch from episode `first` runs in."""
    if not cfg.randomise:
        return 0
    rng = np.random.default_rng([cfg.seed, first, 0x5EED])
    return int(rng.integers(len(cfg.randomise) + 1))


def init_path(cfg: TrainConfig) -> Path:
    """`cfg.init_from` as a file: the path as given, else a shipped model of that name
    (`elevnav.demo.models_dir`, e.g. `metric/navformer-beep.zip`)."""
    from elevnav.demo import models_dir

    path = Path(cfg.init_from)
    if path.exists() or path.is_absolute():
        return path
    return models_dir() / path


def _initial_weights(cfg: TrainConfig, net: torch.nn.Module, net_kwargs: dict[str, Any]) -> None:
    """Load `cfg.init_from`'s network into `net`, refusing a file of another kind."""
    from elevnav.models import load_model

    start, meta = load_model(init_path(cfg))
    mine = (cfg.network, cfg.n_actions, net_kwargs)
    theirs = (meta["network"], meta["n_actions"], meta.get("network_kwargs", {}))
    if mine != theirs:
        raise ValueError(
            f"init_from = {cfg.init_from}: its network, actions and inputs {theirs} are not "
            f"this run's {mine}"
        )
    theirs_world = saved_world(meta["world"], f"init_from = {cfg.init_from}: its world")
    differ = [
        f.name
        for f in fields(cfg.world)
        if getattr(theirs_world, f.name) != getattr(cfg.world, f.name)
    ]
    if differ:
        raise ValueError(
            f"init_from = {cfg.init_from} was trained in another world (its {', '.join(differ)} "
            f"differ from this run's)"
        )
    net.load_state_dict(start.state_dict())


def train(
    cfg: TrainConfig,
    runs_root: str | Path = "runs",
    resume: str | Path | None = None,
    progress: bool = True,
    stop_at: int | None = None,
    run_dir: str | Path | None = None,
    command: str | None = None,
) -> Path:
    """Run (or resume) the whole schedule; returns the run folder: a new one under
    `runs_root`, exactly `run_dir` when given (it must not hold a run yet), or `resume`.
    With `stop_at`, stop at the first checkpoint at or after that RL episode, as an
    interrupted run would, to be continued with `resume`. The folder is locked while the
    run is in it: a second process training in it fails at once. `command`, the command
    line that started or resumed the run, is kept with the run's earlier ones and recorded
    in every model file it writes (`train.commands`)."""
    if resume is not None:
        folder = Path(resume)
        if not (folder / "checkpoint.pt").is_file():
            raise ValueError(
                f"{folder} has no checkpoint.pt yet (it stopped during imitation "
                f"learning): start the run again"
            )
    elif run_dir is not None:
        folder = Path(run_dir)
        if (folder / "config.json").exists():
            raise ValueError(f"{folder} already holds a run: resume it instead")
    else:
        folder = _new_run_dir(cfg, Path(runs_root))
    folder.mkdir(parents=True, exist_ok=True)
    with lock_folder(folder), _flush_subnormals():
        return _train(cfg, folder, resume is not None, progress, stop_at, command)


@contextmanager
def _flush_subnormals() -> Iterator[None]:
    """Compute with subnormal floats as 0 (the CPU's flush-to-zero and denormals-are-zero
    modes, as TensorFlow does by default) for the duration, then back to IEEE arithmetic.
    Once a network saturates, its products underflow, and this CPU computes subnormal
    numbers about 100 times slower: measured here, a NavFormer's SGD step took 44 ms
    instead of 10 (single thread; threads the run starts inherit the mode)."""
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


def _extend(saved: dict[str, Any], cfg: TrainConfig, state: dict[str, Any], run_dir: Path) -> None:
    """Check that a run resumes with the config it was trained with (`saved`), but for
    `rl_episodes`, which may grow past the episodes done: a finished run then goes on
    (`state` back to RL, config.json rewritten), as a run given that many episodes from the
    start would have (the schedule does not depend on where it ends)."""
    mine = json.loads(json.dumps(to_dict(cfg)))
    if {**saved, "rl_episodes": 0} != {**mine, "rl_episodes": 0}:
        raise ValueError(
            f"{run_dir} was trained with another config; resume it with its own (config.json)"
        )
    if cfg.rl_episodes < state["episode"]:
        raise ValueError(
            f"rl_episodes = {cfg.rl_episodes} is below the {state['episode']} RL episodes "
            f"{run_dir} has done"
        )
    if cfg.rl_episodes != saved["rl_episodes"]:
        write_text_atomic(run_dir / "config.json", json.dumps(mine, indent=2) + "\n")
    if state["phase"] == "done" and state["episode"] < cfg.rl_episodes:
        state["phase"] = "rl"


def _load_checkpoint(path: Path) -> dict[str, Any]:
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise ValueError(f"cannot read {path}: {err.strerror}") from None
    try:
        ckpt = torch.load(io.BytesIO(unseal(raw, path)), weights_only=True)
    except DamagedFileError:
        raise
    except Exception as err:  # a sealed file torch cannot read: written by another version
        raise DamagedFileError(f"{path} is not a readable checkpoint ({err})") from None
    missing = {"config", "net", "target", "optimizer", "memory", "generator", "state"} - set(ckpt)
    if missing:
        raise DamagedFileError(f"{path} lacks {', '.join(sorted(missing))}")
    return ckpt


def _train(
    cfg: TrainConfig,
    run_dir: Path,
    resume: bool,
    progress: bool,
    stop_at: int | None,
    command: str | None,
) -> Path:
    """The schedule from where the run folder stands: imitation, RL batches with their
    validations and checkpoints, then the final files (see the module's docstring)."""
    torch.set_num_threads(cfg.threads)
    if cfg.sgd == "fused" and not native_bf16():
        warnings.warn(
            "this CPU has no native bfloat16 (AMX-BF16 or AVX512-BF16): sgd = "
            "'fused' is emulated here and slower than sgd = 'fused-fp32'",
            stacklevel=3,
        )
    run = _Run(cfg, run_dir, resume, progress, command)
    if run.state["phase"] == "imitation":
        run.imitate()
    # The policies keep their traced networks across batches (traces share the weights).
    policy, greedy = (
        ValuePolicy(
            run.net, cfg.n_actions, run.discount, shield=cfg.shield, beep_gate=cfg.beep_gate
        )
        for _ in range(2)
    )
    while run.state["phase"] == "rl" and run.state["episode"] < cfg.rl_episodes:
        ep = run.rl_batch(policy)
        if ep % cfg.validate_every == 0 or ep == cfg.rl_episodes:
            run.validate(greedy, ep)
        if ep % cfg.checkpoint_every == 0 or ep % cfg.validate_every == 0:
            run.checkpoint()
            if stop_at is not None and ep >= stop_at and ep < cfg.rl_episodes:
                run.writer.close()
                return run_dir
    run.finish()
    return run_dir


class _Run:
    """One run's moving parts, new or resumed from `run_dir`'s checkpoint: the network and
    its target, the optimiser, the replay memory, the random generator, the counters
    (`state`, which the checkpoint keeps), the TensorBoard writer and the progress bar; the
    schedule's phases are its methods."""

    def __init__(
        self, cfg: TrainConfig, run_dir: Path, resume: bool, progress: bool, command: str | None
    ):
        from torch.utils.tensorboard import SummaryWriter

        self.cfg, self.run_dir, self.discount = cfg, run_dir, cfg.world.discount
        self._worlds: dict[tuple[bool, int], World] = {}
        robot_in = len(self.world_for(cfg.rl_episodes).robot_features)
        # A holonomic robot's networks keep the default input (and their files stay as before).
        self.net_kwargs: dict[str, Any] = {} if robot_in == ROBOT_IN else {"robot_in": robot_in}
        torch.manual_seed(cfg.seed)
        self.net = make_network(cfg.network, **self.net_kwargs)
        self.target = make_network(cfg.network, **self.net_kwargs)
        if cfg.init_from and not resume:
            _initial_weights(cfg, self.net, self.net_kwargs)
        self.target.load_state_dict(self.net.state_dict())
        self.memory = ReplayMemory(cfg.capacity, cfg.humans_max, robot_in)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.state: dict[str, Any] = {
            "phase": "imitation",
            "episode": 0,
            "sgd_steps": 0,
            "best": None,
            "history": [],
            "elapsed": 0.0,
            "timings": {},
        }
        ckpt: dict[str, Any] = {}
        if resume:
            ckpt = _load_checkpoint(run_dir / "checkpoint.pt")
            self.state = json.loads(ckpt["state"])
            counters = {"phase", "episode", "sgd_steps", "best", "history", "elapsed", "timings"}
            lacking = counters - set(self.state) if isinstance(self.state, dict) else counters
            if lacking:
                raise DamagedFileError(
                    f"{run_dir / 'checkpoint.pt'}: its training state lacks "
                    f"{', '.join(sorted(lacking))}"
                )
            _extend(json.loads(ckpt["config"]), cfg, self.state, run_dir)
            self.net.load_state_dict(ckpt["net"])
            self.target.load_state_dict(ckpt["target"])
            self.memory.load_state_dict(ckpt["memory"])
            self.gen.set_state(ckpt["generator"])
        else:
            write_text_atomic(run_dir / "config.json", json.dumps(to_dict(cfg), indent=2) + "\n")
        if command is not None:
            self.state["commands"] = [*self.state.get("commands", []), command]
        lr = cfg.il_lr if self.state["phase"] == "imitation" else cfg.rl_lr
        self.opt = make_optimizer(cfg.sgd, self.net, lr, cfg.momentum, cfg.threads)
        if "optimizer" in ckpt:
            self.opt.load_state_dict(ckpt["optimizer"])
        self.writer = SummaryWriter(str(run_dir))
        self.bar = _Progress(progress)
        self.t_start = time.time() - self.state["elapsed"]

    def world_for(self, episode: int, variant: int = 0) -> World:
        """The compiled world of `cfg.variants(episode)[variant]` (kept once made)."""
        key = (episode >= self.cfg.free_beep_price_from, variant)
        if key not in self._worlds:
            self._worlds[key] = World(self.cfg.variants(episode)[variant])
        return self._worlds[key]

    def checkpoint(self) -> None:
        """Write `checkpoint.pt` (sealed, atomically): everything a resume needs."""
        self.state["elapsed"] = time.time() - self.t_start
        buf = io.BytesIO()
        torch.save(
            {
                "config": json.dumps(to_dict(self.cfg)),
                "net": self.net.state_dict(),
                "target": self.target.state_dict(),
                "optimizer": self.opt.state_dict(),
                "memory": self.memory.state_dict(),
                "generator": self.gen.get_state(),
                "state": json.dumps(self.state),
            },
            buf,
        )
        write_bytes_atomic(self.run_dir / "checkpoint.pt", seal(buf.getvalue()))

    def save(self, name: str, extra: dict[str, Any]) -> None:
        """Write the network as model file `name` with its training record and `extra`."""
        cfg = self.cfg
        record = {"config": to_dict(cfg), "commands": self.state.get("commands", []), **extra}
        save_model(
            self.run_dir / name,
            self.net,
            cfg.network,
            self.net_kwargs,
            cfg.n_actions,
            cfg.world,
            {"train": record},
        )

    def imitate(self) -> None:
        """1. Imitation learning from ORCA's demonstrations; then on to RL (checkpointed)."""
        cfg, state, memory = self.cfg, self.state, self.memory
        t0 = time.time()
        demos = run_episodes(
            self.world_for(0),
            OrcaPolicy(),
            range(cfg.il_episodes),
            cfg.seed,
            "imitation",
            (cfg.humans_min, cfg.humans_max),
            cfg.humans_max,
            cfg.num_envs,
            record=True,
            on_episode=lambda ep: self.bar.show("demos", ep.index + 1, cfg.il_episodes),
        )
        kept = [e for e in demos if _keep(cfg, e)]
        if kept:
            memory.push(*_stack(kept, [e.returns(self.discount) for e in kept]))
        t1 = time.time()
        if cfg.il_episodes and cfg.il_epochs and memory.size < cfg.batch_size:
            raise ValueError(
                f"batch_size = {cfg.batch_size} is more than the {memory.size} "
                f"rows the demonstrations gave: imitation could not take one SGD "
                f"step (lower batch_size or raise il_episodes)"
            )
        for epoch in range(cfg.il_epochs):
            order = torch.randperm(memory.size, generator=self.gen)
            n_full = memory.size // cfg.batch_size
            batches = order[: n_full * cfg.batch_size].view(n_full, cfg.batch_size)
            loss = fit_batches(
                self.net,
                self.opt,
                memory,
                batches,
                cfg.grad_clip,
                f"imitation (epoch {epoch + 1})",
                state["sgd_steps"],
            )
            state["sgd_steps"] += n_full
            self.writer.add_scalar("losses/imitation_loss", loss, epoch)
            self.bar.show("imitation", epoch + 1, cfg.il_epochs, f"loss {loss:.4f}")
        ok = sum(e.event == "success" for e in demos) / max(1, len(demos))
        self.writer.add_scalar("charts/orca_demo_success", ok, 0)
        state["timings"]["imitation_demos_s"] = t1 - t0
        state["timings"]["imitation_fit_s"] = time.time() - t1
        state["phase"] = "rl"
        self.target.load_state_dict(self.net.state_dict())
        self.opt = make_optimizer(cfg.sgd, self.net, cfg.rl_lr, cfg.momentum, cfg.threads)
        self.checkpoint()

    def rl_batch(self, policy: ValuePolicy) -> int:
        """2. One batch of RL episodes by `policy`, their targets into the memory, the SGD
        after them and the target's refresh when due; returns the RL episodes done."""
        cfg, state, memory = self.cfg, self.state, self.memory
        first = state["episode"]
        last = min(first + cfg.num_envs, cfg.rl_episodes)
        # Never let one batch cross a target refresh, validation or checkpoint point, or
        # the start of the free beep's price.
        for every in (cfg.target_update, cfg.validate_every, cfg.checkpoint_every):
            last = min(last, (first // every + 1) * every)
        if first < cfg.free_beep_price_from:
            last = min(last, cfg.free_beep_price_from)
        t0 = time.time()
        self.net.eval()
        policy.epsilon = cfg.epsilon(first)
        _predict(policy, cfg, self.world_for(first))
        eps = run_episodes(
            self.world_for(first, _batch_world(cfg, first)),
            policy,
            range(first, last),
            cfg.seed,
            "train",
            (cfg.humans_min, cfg.humans_max),
            cfg.humans_max,
            cfg.num_envs,
            record=True,
        )
        kept = [e for e in eps if _keep(cfg, e)]
        if kept:
            ends = cfg.world.observe_time
            targets = [_rl_targets(self.target, e, self.discount, ends) for e in kept]
            memory.push(*_stack(kept, targets))
        t1 = time.time()
        self.net.train()
        steps = cfg.sgd_steps_per_episode * len(eps) if memory.size else 0
        idx = torch.randint(memory.size or 1, (steps, cfg.batch_size), generator=self.gen)
        loss = (
            fit_batches(
                self.net,
                self.opt,
                memory,
                idx,
                cfg.grad_clip,
                f"rl (episodes {first}-{last - 1})",
                state["sgd_steps"],
            )
            if steps
            else float("nan")
        )
        t2 = time.time()
        timings = state["timings"]
        timings["rl_sim_s"] = timings.get("rl_sim_s", 0.0) + t1 - t0
        timings["rl_sgd_s"] = timings.get("rl_sgd_s", 0.0) + t2 - t1
        state["sgd_steps"] += steps
        state["episode"] = last
        self._log_batch(eps, last, policy.epsilon, loss, steps, t1 - t0, t2 - t1)
        if last % cfg.target_update == 0:
            self.target.load_state_dict(self.net.state_dict())
        self.bar.show("rl", last, cfg.rl_episodes, f"loss {loss:.4f} eps {policy.epsilon:.2f}")
        return last

    def _log_batch(
        self,
        eps: list[Episode],
        ep: int,
        epsilon: float,
        loss: float,
        steps: int,
        sim_s: float,
        sgd_s: float,
    ) -> None:
        """A batch's TensorBoard scalars at RL episode `ep`."""
        events = [e.event for e in eps]
        returns = [e.discounted_return(self.discount) for e in eps]
        scalars = {
            "charts/success_rate": events.count("success") / len(eps),
            "charts/collision_rate": events.count("collision") / len(eps),
            "charts/episodic_return": float(np.mean(returns)),
            "charts/epsilon": epsilon,
            "charts/episodes_per_second": len(eps) / max(sim_s, 1e-9),
            "charts/sgd_steps_per_second": steps / max(sgd_s, 1e-9),
            "losses/value_loss": loss,
        }
        for tag, value in scalars.items():
            self.writer.add_scalar(tag, value, ep)

    def validate(self, greedy: ValuePolicy, ep: int) -> None:
        """3. Validation at RL episode `ep`: into the history and TensorBoard, and the best
        so far (under the final reward) written as `best.zip`."""
        cfg, state = self.cfg, self.state
        self.net.eval()
        val = _validate(greedy, cfg, ep - 1)
        for key, value in val.items():
            if value is not None:
                self.writer.add_scalar(f"eval/{key}", value, ep)
        minutes = (time.time() - self.t_start) / 60
        state["history"].append({"episode": ep, "minutes": minutes, **val})
        score = (val["success"], val["reward"])
        priced = ep > cfg.free_beep_price_from  # the best is chosen under the final reward
        if priced and (state["best"] is None or score > tuple(state["best"]["score"])):
            state["best"] = {"episode": ep, "score": list(score), **val}
            self.save("best.zip", {"episode": ep, "validation": val})

    def finish(self) -> None:
        """4. The end: `final.zip` (and `best.zip` if no validation chose one), the last
        checkpoint and `summary.json`."""
        cfg, state = self.cfg, self.state
        state["phase"] = "done"
        state["elapsed"] = time.time() - self.t_start
        self.save("final.zip", {"episode": state["episode"]})
        if state["best"] is None:
            self.save("best.zip", {"episode": state["episode"]})
        self.checkpoint()
        summary = {
            "config": cfg.name,
            "seed": cfg.seed,
            "minutes": state["elapsed"] / 60,
            "sgd_steps": state["sgd_steps"],
            "timings_s": state["timings"],
            "best": state["best"],
            "validation": state["history"],
            "minutes_to_success": minutes_to_success(state["history"], cfg.free_beep_price_from),
        }
        write_text_atomic(self.run_dir / "summary.json", json_text(summary))
        self.writer.close()
