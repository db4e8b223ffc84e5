"""Policies: the ORCA baselines and the value lookahead."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from elevnav.policies import OrcaBeepPolicy, OrcaPolicy, ValuePolicy, make_policy
from elevnav.policies.crowd_model import observed_state
from elevnav.policies.value import ensemble
from elevnav.rollout import run_episodes
from elevnav.world.config import preset
from elevnav.world.dynamics import RUNNING, SUCCESS, World
from elevnav.world.scenarios import Scenario


class _PreferLeftOfDoor(torch.nn.Module):
    """A hand-made value: larger the farther left (relative x of human 0 larger)."""

    def forward(self, robot, humans, mask):
        return -robot[:, 5:6] * 10.0, mask.float()


def _state(world, humans, robot=(0.0, -3.0)):
    sc = Scenario(np.array(humans, dtype=float).reshape(-1, 2), np.array(robot))
    return world.initial_state([sc], 8, [np.random.default_rng(0)])


def test_lookahead_picks_the_action_the_value_prefers():
    world = World(preset("paper"))
    state = _state(world, [[3.0, 8.0]])
    policy = ValuePolicy(_PreferLeftOfDoor(), 17, world.cfg.discount)
    decision = policy.act(world, state)
    assert decision.action[0] == 8  # heading pi: straight left
    np.testing.assert_allclose(decision.velocity[0], [-1.0, 0.0], atol=1e-12)
    q = policy.action_values(world.lookahead(state, 17))
    assert np.argmax(q[0]) == 8


def test_terminal_steps_are_worth_their_reward_only():
    world = World(preset("paper"))
    state = _state(world, [], robot=(0.0, 0.9))
    look = world.lookahead(state, 17)
    q = ValuePolicy(_PreferLeftOfDoor(), 17, world.cfg.discount).action_values(look)
    success = look.event[0] == 1
    assert success.any()
    np.testing.assert_array_equal(q[0, success], look.reward[0, success])


def test_a_two_step_lookahead_scores_each_action_by_the_best_one_after_it():
    world = World(preset("paper"))
    state = _state(world, [[0.0, 1.5], [-2.5, 3.0]], robot=(0.0, -1.2))
    one = ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount)
    two = ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount, depth=2)
    q, gap = two.search_values(world, state, 2)
    for a in range(34):  # one action at a time, through the public step and lookahead
        after, first = world.step(state, np.array([a]))
        assert gap[0, a] == first.gap[0]
        if first.event[0] != RUNNING:  # the episode ended: the reward alone
            assert q[0, a] == first.reward[0]
            continue
        look = world.lookahead(after, 34)
        best = np.max(np.where(one.allowed(look), one.action_values(look), -np.inf))
        assert q[0, a] == pytest.approx(first.reward[0] + world.cfg.discount * best)
    assert two.act(world, state).action[0] == np.argmax(np.where(two._allowed(gap), q, -np.inf))
    with pytest.raises(ValueError, match="depth must be >= 1"):
        ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount, depth=0)


def test_a_deeper_search_recurses_and_a_beam_searches_only_the_best_first_actions():
    world = World(preset("paper"))
    state = _state(world, [[0.0, 1.5], [-2.5, 3.0]], robot=(0.0, -1.2))
    two = ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount, depth=2)
    three = ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount, depth=3, beam=4)
    q3, _ = three.search_values(world, state, 3)
    q1, gap = three.search_values(world, state, 1)
    beam = np.argsort(-np.where(three._allowed(gap), q1, -np.inf)[0], kind="stable")[:4]
    assert set(np.flatnonzero(np.isfinite(q3[0]))) == set(beam)
    for a in beam:  # depth 3 of a = its reward + discount * the best depth-2 score after it
        after, first = world.step(state, np.array([a]))
        q2, gap2 = three.search_values(world, after, 2)
        best = np.max(np.where(three._allowed(gap2), q2, -np.inf))
        expected = first.reward[0] + world.cfg.discount * best * (first.event[0] == RUNNING)
        assert q3[0, a] == pytest.approx(expected)
    gate = np.zeros((1, 34), dtype=bool)
    gate[0, 10:17] = True  # a beam chosen under a gate keeps to what the gate lets through
    q_gated, _ = three.search_values(world, state, 3, gate)
    assert set(np.flatnonzero(np.isfinite(q_gated[0]))) <= set(range(10, 17))
    q2_beam, _ = ValuePolicy(
        _PreferLeftOfDoor(), 34, world.cfg.discount, depth=2, beam=34
    ).search_values(world, state, 2)
    np.testing.assert_array_equal(q2_beam, two.search_values(world, state, 2)[0])
    greedy = ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount)
    narrow = ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount, depth=2, beam=1)
    assert narrow.act(world, state).action[0] == greedy.act(world, state).action[0]
    with pytest.raises(ValueError, match="beam must be"):
        ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount, depth=2, beam=35)


def test_the_beep_gate_opens_only_where_the_way_in_is_blocked_and_yields_to_the_shield():
    from elevnav.world.geometry import N_MOVES

    world = World(preset("paper"))
    row = [[-3.0, 1.2], [-1.0, 1.2], [1.0, 1.2], [3.0, 1.2]]  # shoulder to shoulder: blocked
    free, blocked = (_state(world, h, robot=(0.0, -3.0)) for h in (row[:3], row))
    policy = ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount, beep_gate=True)
    assert policy.gate(world, free).tolist() == [[True] * N_MOVES + [False] * N_MOVES]
    assert policy.gate(world, blocked).all()
    assert ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount).gate(world, free) is None
    for _ in range(3):  # stepping on, no beep while the way stays free
        decision = policy.act(world, free)
        assert not decision.beep[0]
        free, _ = world.step(free, decision.action)
    gap = np.full((1, 34), -0.5)  # every action collides...
    gap[0, N_MOVES + 2] = 0.5  # ...but a beep: the shield opens the gate for it
    gate = policy.gate(world, _state(world, row[:3], robot=(0.0, -3.0)))
    assert np.flatnonzero(policy._allowed(gap, gate)).tolist() == [N_MOVES + 2]
    gap[0, 3] = 0.5  # a safe move too: the gate holds
    assert np.flatnonzero(policy._allowed(gap, gate)).tolist() == [3]
    gap[:] = -0.5  # nothing safe: every move the gate lets through
    assert np.flatnonzero(policy._allowed(gap, gate)).tolist() == list(range(N_MOVES))


def test_a_model_trained_with_the_gate_acts_with_it(tmp_path):
    from elevnav.models import load_policy, save_model
    from elevnav.nets import make_network

    net, cfg = make_network("sarl"), preset("paper")
    for gate in (False, True):
        extra = {"train": {"config": {"beep_gate": gate}}}
        save_model(tmp_path / "m.zip", net, "sarl", {}, 34, cfg, extra)
        assert load_policy(tmp_path / "m.zip")[0].beep_gate is gate


class _PreferRightOfDoor(torch.nn.Module):
    def forward(self, robot, humans, mask):
        return robot[:, 5:6] * 4.0, mask.float()


def test_an_ensemble_acts_on_the_mean_of_its_members_values():
    world = World(preset("paper"))
    state = _state(world, [[3.0, 8.0]])
    look = world.lookahead(state, 17)
    left, right = (
        ValuePolicy(n(), 17, world.cfg.discount) for n in (_PreferLeftOfDoor, _PreferRightOfDoor)
    )
    both = ensemble([left, right])
    expected = (left.action_values(look) + right.action_values(look)) / 2
    np.testing.assert_allclose(both.action_values(look), expected, rtol=1e-6)
    assert both.act(world, state).action[0] == 8  # the left-preferring value is the larger
    assert ensemble([right]).act(world, state).action[0] == right.act(world, state).action[0]
    with pytest.raises(ValueError, match="share their actions"):
        ensemble([left, ValuePolicy(_PreferRightOfDoor(), 33, world.cfg.discount)])
    gated = ValuePolicy(_PreferLeftOfDoor(), 17, world.cfg.discount, depth=3, beam=4)
    gated.beep_gate = True
    both = ensemble([gated, right])
    assert (both.depth, both.beam, both.beep_gate) == (3, 4, True)  # decides as its first


def test_orca_drives_into_an_empty_cabin():
    world = World(preset("paper"))
    eps = run_episodes(world, OrcaPolicy(), range(3), 0, "test", (0, 0), 8, 3)
    assert all(e.event == "success" for e in eps)
    assert all(e.beeps == 0 for e in eps)


def test_orca_beeps_only_when_blocked():
    world = World(preset("paper"))
    blocked = _state(world, [[0.0, 1.4]], robot=(0.0, -1.0))
    free = _state(world, [[3.0, 9.0]], robot=(0.0, -1.0))
    policy = make_policy("orca-beep")
    assert isinstance(policy, OrcaBeepPolicy)
    assert policy.act(world, blocked).beep[0]
    assert not policy.act(world, free).beep[0]


def test_episodes_do_not_depend_on_batching():
    world = World(preset("paper"))
    a = run_episodes(world, OrcaPolicy(), range(6), 3, "validation", (5, 8), 8, num_envs=6)
    b = run_episodes(world, OrcaPolicy(), range(6), 3, "validation", (5, 8), 8, num_envs=2)
    assert [e.rewards for e in a] == [e.rewards for e in b]
    assert [e.event for e in a] == [e.event for e in b]


def test_an_observed_search_takes_only_actions_its_shield_allows():
    """The metric exit model's own rule (observed crowd, 3 deep over the 4 best) with two people
    waiting outside: its beam is chosen by the gaps the shield judges by (each beep by the worse
    of heeded and not), so it never takes a predicted collision where a safe action exists. (Its
    beam was once chosen on the heeded gaps alone: where only beeps were safe so, every allowed
    action lay outside the beam and it drove into a person at step 7 of this case.)"""
    from elevnav.config import override
    from elevnav.evaluation.cases import case_indices
    from elevnav.models import load_policy
    from elevnav.policies.value import doubt_beeps
    from elevnav.rollout import episode_rng, episode_scenario

    policy, own = load_policy(
        Path(__file__).resolve().parents[1] / "models/metric/exit-navformer-beep.zip"
    )
    assert (policy.crowd_model, policy.depth, policy.beam) == ("observed", 3, 4)
    cfg = override(own, ["landing_humans=2", "crowd=[3,6]"])
    world, k = World(cfg), case_indices(4, 3, 0)[2]
    state = world.initial_state(
        [episode_scenario(0, "test", k, cfg, 4)], 4, [episode_rng(0, "test", k)]
    )
    for _ in range(40):
        seen = observed_state(state, "observed", cfg.time_step)
        gap = doubt_beeps(World(own).lookahead(seen, 34).gap)[0]
        action = policy.choose(world, state).action
        assert gap[action[0]] >= 0.0 or not (gap >= 0.0).any()
        state, out = world.step(state, action)
        if out.event[0] != RUNNING:
            break
    assert out.event[0] == SUCCESS
