"""The value-based policy: a one-step lookahead through the world model and a value network."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from elevnav.errors import NonFiniteError
from elevnav.policies.base import Decision
from elevnav.policies.crowd_model import CROWD_MODELS, observed_state
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import RUNNING, Lookahead, World, WorldState, robot_features
from elevnav.world.geometry import N_MOVES
from elevnav.world.reach import ways_blocked

if TYPE_CHECKING:  # PyTorch only where a network is given: an ONNX policy runs without it
    import torch

ValueFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""V (B,) of float32 robot (B, R), humans (B, N, 7) and mask (B, N) int8."""


class Choice(NamedTuple):
    """Per scene: the action taken, its score (reward + discount * V(next), or the searched
    score), and whether the shield or the beep gate overrode the network's best action."""

    action: np.ndarray
    score: np.ndarray
    overridden: np.ndarray


class ValuePolicy:
    """CrowdNav's deep V-learning policy: for every action, one simulated step gives the next
    observation and reward; the action maximising reward + discount * V(next) is taken (the
    reward alone where the step ends the episode). `epsilon` > 0 explores: each scene takes a
    uniformly random action with that probability, drawn from the scene's own generator.
    All actions of all scenes go through the simulator and the network in one call each.

    With `shield` (the default) the policy never takes an action whose lookahead predicts a
    collision (with a human or a wall) while one without exists, exploring or not; where
    every action collides it picks among all, as without the shield. With `shield_margin`
    > 0 it first keeps to the actions whose predicted gap to every person and wall stays at
    least that (in the world's units: metres in the metric world), where any does; with
    `shield_hold` too, where none does, to the actions that keep the widest gap any does
    (without it, to those predicted not to collide).
    `shield=False` is the paper's unshielded policy. `depth` > 1 searches deeper (not in the
    paper): each action is stepped through the world and scored by its reward plus the
    discount times the best score of depth - 1 after it; with `beam` = k only the k best
    allowed actions by the one-step score are searched at each level (the others are not
    taken), else every one: depth 2 costs 34 times the network calls (E16 in
    docs/experiments.md), depth 2 with a beam of k about k + 1 times, depth 3 with a beam of
    4 about 21 times (E17: +0.068 success by the door, 8 humans, 3 seeds); the shield judges
    the first step. With
    `beep_gate` the beep is allowed only in scenes whose way in is
    blocked now (`elevnav.world.reach.way_blocked` on the current places; judged on the first
    step of a search). A non-finite value from the network raises NonFiniteError:
    the policy refuses to act on it. `value` replaces the network by another function of
    the same inputs (the ONNX runtime's, `elevnav.deploy.onnx_model`); `fused=False` runs
    the network traced by PyTorch even where it has a fused forward.

    `crowd_model` (`elevnav.policies.crowd_model`) is what the lookahead assumes of the crowd:
    `exact`, the simulator's hidden state (the default, as trained), or `observed`, only what
    a robot sees; with `model_world` the lookahead steps that world instead of the one it acts
    in (a robot's model of a world it cannot see: the simulator's `--set`s stay unknown to it).
    A lookahead that does not know the crowd's hidden state cannot know who will heed a beep:
    its shield judges each beep action by the worse of the gap predicted if people heed it and
    if they do not (`doubt_beeps`); its values still expect them to."""

    name = "value"

    def __init__(
        self,
        net: torch.nn.Module | None,
        n_actions: int,
        discount: float,
        epsilon: float = 0.0,
        shield: bool = True,
        value: ValueFn | None = None,
        fused: bool = True,
        depth: int = 1,
        beam: int | None = None,
        beep_gate: bool = False,
        crowd_model: str = "exact",
        model_world: World | None = None,
        shield_margin: float = 0.0,
        shield_hold: bool = False,
    ):
        if (net is None) == (value is None):
            raise ValueError("a ValuePolicy takes a network or a value function, one of them")
        self.net = net
        self.n_actions = n_actions
        self.search(depth, beam)
        self.discount = discount
        self.epsilon = epsilon
        self.shield = shield
        self.shield_margin = shield_margin
        self.shield_hold = shield_hold
        self.beep_gate = beep_gate
        self.predict(crowd_model, model_world)
        self.trained_world: WorldConfig | None = None
        """The world its model file records (set by the loaders; None for a bare network)."""
        self.model_set: tuple[str, ...] = ()
        """The changes (`key=value`) to that world which an observed lookahead predicts (its
        file's decision rule's `model_set`, and an evaluation's `--model-set`)."""
        self._traced: dict[tuple[int, ...], torch.jit.ScriptModule] = {}
        if value is None and net is not None and fused:
            from elevnav.nets.fused import FusedValue

            if FusedValue.supports(net):
                value = FusedValue(net)
        self._value_fn = value

    def predict(self, crowd_model: str, model_world: World | None = None) -> None:
        """Look ahead with `crowd_model` (`exact` or `observed`, see the class) in
        `model_world` (None: the world the policy acts in)."""
        if crowd_model not in CROWD_MODELS:
            raise ValueError(
                f"unknown crowd model {crowd_model!r}; choose one of {list(CROWD_MODELS)}"
            )
        self.crowd_model, self.model_world = crowd_model, model_world

    @property
    def shield_margin(self) -> float:
        """The gap the shield keeps where any action does (0: no overlap only)."""
        return self._shield_margin

    @shield_margin.setter
    def shield_margin(self, margin: float) -> None:
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ValueError(f"shield_margin must be finite and >= 0, got {margin}")
        self._shield_margin = float(margin)

    @property
    def shield_hold(self) -> bool:
        """Whether the shield holds its margin where no action keeps it (the widest gap)."""
        return self._shield_hold

    @shield_hold.setter
    def shield_hold(self, hold: bool) -> None:
        if not isinstance(hold, bool | np.bool_):
            raise ValueError(f"shield_hold must be True or False, got {hold!r}")
        self._shield_hold = bool(hold)

    def search(self, depth: int, beam: int | None = None) -> None:
        """Decide by a search `depth` steps deep over the `beam` best actions per level (every
        action where None); depth 1 is the paper's one-step lookahead."""
        if depth < 1:
            raise ValueError(f"depth must be >= 1 (1: the paper's lookahead), got {depth}")
        if beam is not None and not 1 <= beam <= self.n_actions:
            raise ValueError(f"beam must be None or 1..{self.n_actions} actions, got {beam}")
        self.depth, self.beam = depth, beam

    def _value(self, robot: np.ndarray, humans: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """V (B,) of a batch: through the network's fused float32 forward where it has one
        (`elevnav.nets.fused.FusedValue`: the same values to ~1e-7, 2-3x faster than
        PyTorch at these sizes), else the network traced for this input shape (traced
        modules share the network's weights and give bit-identical values)."""
        if self._value_fn is not None:
            return self._value_fn(robot, humans, mask)
        import torch

        assert self.net is not None
        key = tuple(humans.shape)
        inputs = (torch.from_numpy(robot), torch.from_numpy(humans), torch.from_numpy(mask))
        with torch.no_grad():
            fn = self._traced.get(key)
            if fn is None:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", torch.jit.TracerWarning)
                    fn = self._traced[key] = torch.jit.trace(self.net, inputs, check_trace=False)
            return fn(*inputs)[0].numpy()[:, 0]

    def action_values(self, look: Lookahead) -> np.ndarray:
        """reward + discount * V(next) (B, A) of a lookahead."""
        b, a = look.reward.shape
        n = look.mask.shape[-1]
        value = self._value(
            np.ascontiguousarray(look.robot.reshape(b * a, -1)),
            np.ascontiguousarray(look.humans.reshape(b * a, n, -1)),
            np.ascontiguousarray(look.mask.reshape(b * a, n)),
        )
        if not np.all(np.isfinite(value)):
            bad = value[~np.isfinite(value)][0]
            raise NonFiniteError(
                f"the value network gave a non-finite value ({bad}): the "
                f"policy refuses to act on it"
            )
        v = value.reshape(b, a).astype(np.float64)
        return look.reward + self.discount * np.where(look.event == RUNNING, v, 0.0)

    def allowed(self, look: Lookahead) -> np.ndarray:
        """(B, A) the actions the policy may take: under the shield those predicted not to
        collide (every action in a scene where all collide); every action without it."""
        return self._allowed(look.gap)

    def _allowed(self, gap: np.ndarray, gate: np.ndarray | None = None) -> np.ndarray:
        """The actions `gate` (B, A) lets through (every one where None), of them under the
        shield those whose predicted gap (`Lookahead.gap`) keeps the shield's margin, else
        those predicted not to collide (gap >= 0), else every one; with `shield_hold`, those
        keeping the margin, else the widest gap any action keeps. Where none of these is
        open, the safe ones the gate shut out (the shield comes first)."""
        everything = np.ones(gap.shape, dtype=np.bool_)
        open_ = everything if gate is None else gate
        if not self.shield:
            return open_
        if self.shield_hold:
            choice = gap >= np.minimum(self.shield_margin, gap.max(axis=1, keepdims=True))
        else:
            choice = everything
            for margin in sorted({0.0, self.shield_margin}):  # the strictest level any keeps
                safe = gap >= margin
                choice = np.where(safe.any(axis=1, keepdims=True), safe, choice)
        return np.where((choice & open_).any(axis=1, keepdims=True), choice & open_, choice)

    def gate(self, world: World, state: WorldState) -> np.ndarray | None:
        """(B, A) the actions the beep gate lets through: the moves everywhere, the beeps
        where the way in is blocked now; None without the gate."""
        if not self.beep_gate:
            return None
        blocked = ways_blocked(world.cfg, state.human_pos, state.mask, state.robot_pos)
        return blocked[:, None] | (np.arange(self.n_actions) < N_MOVES)[None]

    def search_values(
        self,
        world: World,
        state: WorldState,
        depth: int,
        gate: np.ndarray | None = None,
        doubt: bool = False,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(B, A) each action's score searched `depth` steps deep (reward + discount * V(next)
        at depth 1; reward + discount * the best allowed score of depth - 1 after the action
        deeper; -inf for an action outside the beam, chosen among those `gate` and the shield
        let through), and (B, A) the gap of its first step (`Lookahead.gap`: < 0 is a
        collision; with `doubt`, `doubt_beeps`'s, by which the shield and the beam judge)."""
        b, a = len(state.step), self.n_actions
        if depth == 1:
            look = world.lookahead(state, a)
            return self.action_values(look), doubt_beeps(look.gap) if doubt else look.gap
        if self.beam is None or self.beam == a:
            rows, actions = np.repeat(np.arange(b), a), np.tile(np.arange(a), b)
            gap = None
        else:
            q1, gap = self.search_values(world, state, 1, doubt=doubt)
            allowed = self._allowed(gap, gate)
            ranked = np.argsort(-np.where(allowed, q1, -np.inf), axis=1, kind="stable")
            rows = np.repeat(np.arange(b), self.beam)
            actions = ranked[:, : self.beam].ravel()
        after, first = world.step(state.take(rows), actions)
        q_next, gap_next = self.search_values(world, after, depth - 1)
        best = np.max(np.where(self._allowed(gap_next), q_next, -np.inf), axis=1)
        q = np.full((b, a), -np.inf)
        q[rows, actions] = first.reward + self.discount * np.where(
            first.event == RUNNING, best, 0.0
        )
        if gap is None:
            gap = first.gap.reshape(b, a)
            gap = doubt_beeps(gap) if doubt else gap
        return q, gap

    def choose(
        self, world: World, state: WorldState, rngs: list[np.random.Generator] | None = None
    ) -> Choice:
        """The best allowed action of every scene (epsilon-greedy when epsilon > 0 and rngs
        given: a uniformly random allowed action with probability epsilon), looked ahead
        with the policy's crowd model in its model world."""
        model = self.model_world or world
        self._check_world(model)
        seen = observed_state(state, self.crowd_model, model.cfg.time_step, model.cfg.compliance)
        gate = self.gate(model, seen)
        doubt = self.crowd_model != "exact" and self.n_actions > N_MOVES
        q, gap = self.search_values(model, seen, self.depth, gate, doubt)
        allowed = self._allowed(gap, gate)
        actions = np.argmax(np.where(allowed, q, -np.inf), axis=1)
        overridden = actions != np.argmax(q, axis=1)
        if self.epsilon > 0 and rngs is not None:
            for i, rng in enumerate(rngs):
                if rng.random() < self.epsilon:
                    choices = np.flatnonzero(allowed[i])
                    actions[i] = choices[rng.integers(len(choices))]
        return Choice(actions, q[np.arange(len(actions)), actions], overridden)

    def _check_world(self, world: World) -> None:
        """Refuse a world whose robot the network's inputs do not describe (a model of the
        other drive, or of the time left, asked to act there)."""
        trained = self.trained_world
        if trained is None or world.cfg is trained:
            return
        mine = robot_features(trained)
        if world.robot_features != mine:
            raise ValueError(
                f"this model was trained for a {trained.kinematics} robot whose inputs are "
                f"{len(mine)} features ({', '.join(mine)}); the world it is asked to act in "
                f"has a {world.cfg.kinematics} robot with {len(world.robot_features)} "
                f"({', '.join(world.robot_features)}): load it with its own world"
            )

    def act(
        self, world: World, state: WorldState, rngs: list[np.random.Generator] | None = None
    ) -> Decision:
        """`choose`'s actions as a Decision (the velocities in `world`)."""
        choice = self.choose(world, state, rngs)
        return Decision.of_actions(world, state, choice.action, choice.overridden)


def doubt_beeps(gap: np.ndarray) -> np.ndarray:
    """(B, 34) gaps with each beep action judged by the worse of its own predicted gap and its
    move's without the beep: what the shield of a robot that cannot know who will heed a beep
    keeps to (with the robot unseen, people who ignore the beep move as if it had not sounded)."""
    out = gap.copy()
    out[:, N_MOVES:] = np.minimum(gap[:, N_MOVES:], gap[:, :N_MOVES])
    return out


def ensemble(policies: list[ValuePolicy]) -> ValuePolicy:
    """One value policy whose V is the mean of `policies`' (models of one variant trained in
    one world, e.g. the seeds of a recipe): the same actions, discount, shield, search and beep
    gate as the first. Averaging the seeds' values averages out the errors each seed makes alone."""
    if not policies:
        raise ValueError("an ensemble needs at least one policy")
    first = policies[0]
    if any((p.n_actions, p.discount) != (first.n_actions, first.discount) for p in policies):
        raise ValueError("an ensemble's policies must share their actions and discount")

    def mean_value(robot: np.ndarray, humans: np.ndarray, mask: np.ndarray) -> np.ndarray:
        return np.mean([p._value(robot, humans, mask) for p in policies], axis=0)

    out = ValuePolicy(
        None,
        first.n_actions,
        first.discount,
        shield=first.shield,
        value=mean_value,
        depth=first.depth,
        beam=first.beam,
        beep_gate=first.beep_gate,
        shield_margin=first.shield_margin,
        shield_hold=first.shield_hold,
        crowd_model=first.crowd_model,
        model_world=first.model_world,
    )
    out.trained_world = first.trained_world
    return out
