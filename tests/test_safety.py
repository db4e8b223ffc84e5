"""Trust: the safety shield, collisions by cause, and non-finite numbers that stop everything."""

from __future__ import annotations

import hashlib
import io
import json
import zipfile

import numpy as np
import pytest
import torch
from test_train import TINY

from elevnav.evaluation import summarize
from elevnav.models import ModelFileError, load_model, load_policy, save_model
from elevnav.nets import NonFiniteError, make_network
from elevnav.policies import ValuePolicy
from elevnav.policies.base import Decision
from elevnav.rollout import run_episodes
from elevnav.train import load_train_config, train
from elevnav.world.dynamics import COLLISION, COLLISION_CAUSES


class _Constant(torch.nn.Module):
    """V = c everywhere: with c far below the collision reward, crashing looks best."""

    def __init__(self, c: float):
        super().__init__()
        self.c = torch.nn.Parameter(torch.tensor(c))

    def forward(self, robot, humans, mask):
        return self.c.expand(len(robot), 1), mask.float()


class _TowardGoal(torch.nn.Module):
    """V falls with the distance to the goal, steeply enough that a crash beats a detour."""

    def forward(self, robot, humans, mask):
        return -3.0 * robot[:, :1] - 5.0, mask.float()


def test_the_shield_refuses_a_predicted_collision(make_state):
    world, state = make_state([[0.0, 1.2]], robot=(0.0, -1.0))
    look = world.lookahead(state, 17)
    assert (look.event[0] == COLLISION).any() and (look.event[0] != COLLISION).any()
    bare = ValuePolicy(_Constant(-100.0), 17, world.cfg.discount, shield=False)
    shielded = ValuePolicy(_Constant(-100.0), 17, world.cfg.discount)
    assert look.event[0, bare.act(world, state).action[0]] == COLLISION
    assert look.event[0, shielded.act(world, state).action[0]] != COLLISION
    explorer = ValuePolicy(_Constant(0.0), 17, world.cfg.discount, epsilon=1.0)
    rngs = [np.random.default_rng(i) for i in range(1)]
    picks = {int(explorer.act(world, state, rngs).action[0]) for _ in range(200)}
    assert len(picks) > 5 and all(look.event[0, a] != COLLISION for a in picks)


def test_the_last_step_crash_is_gone_under_the_shield(make_state):
    world, state = make_state([[0.0, 1.2]], robot=(0.0, -1.0))
    state.step[:] = world.cfg.max_steps - 1  # the step the time limit ends
    for shield, want in ((False, "last_step"), (True, "timeout")):
        policy = ValuePolicy(_Constant(5.0), 17, world.cfg.discount, shield=shield)
        decision = policy.act(world, state)
        assert bool(decision.overridden[0]) == shield  # the crash was the network's best
        _, out = world.step_velocity(state, decision.velocity, decision.beep)
        got = (
            "last_step"
            if out.event[0] == COLLISION
            and world.collision_cause(state, 0, decision.velocity[0]) == "last_step"
            else ("timeout" if out.event[0] == 3 else "other")
        )
        assert got == want


def test_overrides_are_counted_per_1000_decisions_and_at_the_time_limit():
    from elevnav.rollout import Episode
    from elevnav.world.config import preset
    from elevnav.world.scenarios import Scenario

    cfg = preset("paper")
    sc = Scenario(np.zeros((0, 2)), np.zeros(2))
    last = cfg.max_steps - 1
    eps = [
        Episode(0, sc, "timeout", rewards=[0.0] * cfg.max_steps, overrides=[3, last]),
        Episode(1, sc, "success", rewards=[0.0] * 14, overrides=[13]),
        Episode(2, sc, "success", rewards=[0.0] * 10),
    ]
    r = summarize(5, eps, cfg)
    assert r.overrides == pytest.approx(1000 * 3 / (cfg.max_steps + 24))
    assert r.overrides_at_limit == pytest.approx(1 / 3)
    none = summarize(5, eps[2:], cfg)
    assert none.overrides == 0.0 and np.isnan(none.overrides_at_limit)


def test_collision_causes(make_state):
    world, state = make_state([[0.0, 1.2]], robot=(0.0, -1.0))
    assert world.collision_cause(state, 0, np.array([0.0, 1.0])) == "robot"
    world, state = make_state([[3.0, 8.0]], robot=(-2.9, 1.5))
    assert world.collision_cause(state, 0, np.array([-1.0, 0.0])) == "wall"
    # A human walks toward a robot that stands still: the human's fault.
    world, state = make_state([[0.0, 5.1]], robot=(0.0, 3.0))
    state.human_goal[0, 0] = [0.0, 1.5]
    _, out = world.step_velocity(state, np.zeros((1, 2)), np.zeros(1, bool))
    assert out.event[0] == COLLISION
    assert world.collision_cause(state, 0, np.zeros(2)) == "human"


class _Stay:
    """Stands still wherever it is."""

    name = "stay"

    def act(self, world, state, rngs=None):
        b = len(state.step)
        return Decision(np.zeros((b, 2)), np.zeros(b, bool), np.full(b, -1))


def test_an_episode_names_the_cause_of_the_step_it_collided_in():
    """A person walks to the door line where the robot stands: theirs, in a rollout whose every
    slot is live (the step's start, not its end, decides)."""
    from elevnav.world.config import preset
    from elevnav.world.dynamics import World
    from elevnav.world.scenarios import Scenario

    world = World(preset("paper", door_turn=1.0))
    sc = Scenario(np.array([[0.0, 3.0]]), np.array([0.0, 0.0]))
    (ep,) = run_episodes(world, _Stay(), range(1), 0, "test", (1, 1), 1, 1, scenarios=[sc])
    assert (ep.event, ep.cause, len(ep.rewards)) == ("collision", "human", 15)


def test_causes_partition_the_collisions():
    from elevnav.world.config import preset
    from elevnav.world.dynamics import World

    cfg = preset("paper")
    world = World(cfg)
    eps = run_episodes(
        world,
        ValuePolicy(_TowardGoal(), 17, cfg.discount, shield=False),
        range(12),
        0,
        "test",
        (8, 8),
        8,
        12,
    )
    r = summarize(8, eps, cfg)
    assert r.collision > 0
    assert sum(getattr(r, f"collision_{c}") for c in COLLISION_CAUSES) == pytest.approx(r.collision)
    assert all(e.cause in COLLISION_CAUSES for e in eps if e.event == "collision")
    shielded = run_episodes(
        world, ValuePolicy(_TowardGoal(), 17, cfg.discount), range(12), 0, "test", (8, 8), 8, 12
    )
    assert summarize(8, shielded, cfg).collision < r.collision


def test_a_non_finite_value_is_refused(make_state):
    world, state = make_state([[0.0, 4.0]])
    with pytest.raises(NonFiniteError, match="non-finite value"):
        ValuePolicy(_Constant(float("nan")), 17, world.cfg.discount).act(world, state)


@pytest.mark.parametrize("sgd", ["fused", "autograd"])
def test_divergence_stops_training_and_saves_nothing(tmp_path, sgd):
    cfg = load_train_config("sarl", [*TINY, "il_lr=1e9", f"sgd={sgd}"])
    with pytest.raises(NonFiniteError, match=r"imitation \(epoch \d+\): .*SGD step \d+"):
        train(cfg, runs_root=tmp_path, progress=False)
    (run,) = tmp_path.iterdir()
    assert not any((run / f).exists() for f in ("checkpoint.pt", "best.zip", "final.zip"))


def _zip(path, meta, state):
    """A model file written by hand (its weights' hash recomputed, or left out)."""
    weights = io.BytesIO()
    torch.save(state, weights)
    if isinstance(meta, dict):
        meta = {**meta, "weights_sha256": hashlib.sha256(weights.getvalue()).hexdigest()}
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("meta.json", json.dumps(meta))
        zf.writestr("weights.pt", weights.getvalue())


def test_non_finite_or_inconsistent_model_files_are_refused(tmp_path):
    from elevnav.config import to_dict
    from elevnav.world.config import preset

    net = make_network("sarl")
    save_model(tmp_path / "ok.zip", net, "sarl", {}, 17, preset("paper"))
    _, meta = load_model(tmp_path / "ok.zip")
    state = net.state_dict()
    with torch.no_grad():
        next(net.parameters())[0, 0] = float("nan")
    with pytest.raises(NonFiniteError, match="refusing to write"):
        save_model(tmp_path / "nan.zip", net, "sarl", {}, 17, preset("paper"))
    assert not (tmp_path / "nan.zip").exists()
    _zip(tmp_path / "nan.zip", meta, net.state_dict())
    with pytest.raises(ModelFileError, match="non-finite"):
        load_model(tmp_path / "nan.zip")
    _zip(tmp_path / "list.zip", [1, 2], state)
    with pytest.raises(ModelFileError, match="holds a list"):
        load_model(tmp_path / "list.zip")
    for key in ("network", "n_actions", "world"):
        _zip(tmp_path / "lack.zip", {k: v for k, v in meta.items() if k != key}, state)
        with pytest.raises(ModelFileError, match=f"lacks {key}"):
            load_model(tmp_path / "lack.zip")
    _zip(tmp_path / "acts.zip", {**meta, "n_actions": 20}, state)
    with pytest.raises(ModelFileError, match="n_actions = 20"):
        load_model(tmp_path / "acts.zip")
    assert meta["world"] == to_dict(preset("paper"))
    gate = {**meta, "train": {"config": {"beep_gate": "no"}}}
    _zip(tmp_path / "gate.zip", gate, make_network("sarl").state_dict())
    with pytest.raises(ModelFileError, match="beep_gate = 'no' is not true or false"):
        load_policy(tmp_path / "gate.zip")


def test_a_zip_bomb_is_refused_before_it_is_read(tmp_path):
    """weights.pt that would unpack past the limit: refused from the zip's directory, without
    decompressing it."""
    from elevnav.models import MEMBER_LIMITS

    bomb = tmp_path / "bomb.zip"
    chunk = bytes(1 << 20)
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("meta.json", json.dumps({"format": "x"}))
        with zf.open("weights.pt", "w", force_zip64=True) as member:
            for _ in range(MEMBER_LIMITS["weights.pt"] // len(chunk) + 1):
                member.write(chunk)
    assert bomb.stat().st_size < 2 << 20
    with pytest.raises(ModelFileError, match="would unpack to"):
        load_model(bomb)


def test_an_edited_meta_is_refused_naming_what_was_edited(tmp_path):
    from pathlib import Path

    source = Path(__file__).resolve().parents[1] / "models" / "navformer-beep.zip"
    with zipfile.ZipFile(source) as zf:
        meta, weights = json.loads(zf.read("meta.json")), zf.read("weights.pt")
    for change, message in (
        ({"n_actions": 17}, "n_actions = 17 but its training had beep = true"),
        ({"version": "1"}, "version '1' is unsupported"),
    ):
        with zipfile.ZipFile(tmp_path / "x.zip", "w") as zf:
            zf.writestr("meta.json", json.dumps({**meta, **change}))
            zf.writestr("weights.pt", weights)
        with pytest.raises(ModelFileError, match=message):
            load_model(tmp_path / "x.zip")
