"""Every row of the reward table (SPEC.md section 1) with exact values."""

from __future__ import annotations

import numpy as np
import pytest

from elevnav.world.dynamics import EVENTS, TERMS

UP = 4  # move k = 4 heads straight into the cabin (+y)
STAY = 16
BEEP = 17


def _run(world, state, actions):
    rewards, outs = [], []
    for a in actions:
        state, out = world.step(state, np.array([a]))
        rewards.append(out.reward[0])
        outs.append(out)
    return state, rewards, outs


def test_empty_cabin_straight_in(make_state):
    world, state = make_state()
    state, rewards, outs = _run(world, state, [UP] * 16)
    assert state.robot_pos[0, 1] == 1.0
    assert state.step[0] * world.cfg.time_step == 4.0
    assert rewards[:15] == [-0.01] * 15
    assert rewards[15] == 10.75
    assert [EVENTS[o.event[0]] for o in outs] == ["running"] * 15 + ["success"]


def test_success_reward_depends_on_time(make_state):
    world, state = make_state()
    state, rewards, _ = _run(world, state, [STAY] * 4 + [UP] * 16)
    assert rewards[-1] == 10 + (9.0 - 5.0) * 0.15


def test_collision_with_a_human(make_state):
    world, state = make_state(humans=[[0.0, 2.2]], robot=[0.0, 0.0])
    _, rewards, outs = _run(world, state, [UP])
    assert EVENTS[outs[0].event[0]] == "collision"
    assert rewards == [-0.25]
    assert outs[0].d_t[0] == pytest.approx(-0.05, abs=1e-12)


def test_collision_is_checked_during_the_step(make_state):
    # The robot passes the human sideways: the closest approach lies inside the step.
    world, state = make_state(
        humans=[[0.0, 3.0]], robot=[-2.0, 0.95], time_step=4.0, time_limit=36.0
    )
    state, out = world.step(state, np.array([0]))  # heading 0: +x, 4 units in one step
    assert out.d_t[0] == pytest.approx(3.0 - 0.95 - 2.0, abs=1e-12)
    assert EVENTS[out.event[0]] == "running"


def test_collision_with_a_wall(make_state):
    world, state = make_state(robot=[3.0, -1.0], door_width=4.0)
    _, rewards, outs = _run(world, state, [UP])
    assert EVENTS[outs[0].event[0]] == "collision"
    assert rewards == [-0.25]


def test_timeout_after_36_steps(make_state):
    world, state = make_state()
    _, rewards, outs = _run(world, state, [STAY] * 36)
    assert rewards == [0.0] * 35 + [-2.0]
    assert EVENTS[outs[-1].event[0]] == "timeout"
    assert all(EVENTS[o.event[0]] == "running" for o in outs[:-1])


def test_stay_is_free_and_beeping_costs(make_state):
    world, state = make_state()
    _, rewards, outs = _run(world, state, [STAY, STAY + BEEP, UP + BEEP])
    assert rewards == [0.0, -0.1, -0.01 + -0.1]
    assert [bool(o.beeped[0]) for o in outs] == [False, True, True]
    terms = dict(zip(TERMS, outs[2].terms[0]))
    assert terms["step"] == -0.01 and terms["beep"] == -0.1


def test_a_beep_where_the_way_is_free_can_cost_apart(make_state):
    row = [[-3.0, 2.0], [0.0, 2.0], [3.0, 2.0]]  # gaps of 1 across the cabin: nobody passes
    for humans, beep in (([[0.0, 2.0]], -0.5), (row, -0.1)):  # free, blocked
        world, state = make_state(humans=humans, reward_beep_free=-0.5)
        look = world.lookahead(state, 34)
        for a, reward in ((STAY, 0.0), (STAY + BEEP, beep), (UP + BEEP, -0.01 + beep)):
            _, out = world.step(state, np.array([a]))
            assert out.reward[0] == look.reward[0, a] == reward
            assert dict(zip(TERMS, out.terms[0]))["beep"] == (beep if a >= BEEP else 0.0)


def test_discomfort(make_state):
    world, state = make_state(humans=[[0.0, 2.4]], robot=[0.0, 0.0])
    _, rewards, outs = _run(world, state, [UP])
    d_t = outs[0].d_t[0]
    assert d_t == pytest.approx(0.15, abs=1e-12)
    assert rewards == [-0.1 + d_t / 2]
    assert dict(zip(TERMS, outs[0].terms[0]))["discomfort"] == rewards[0]


def test_stay_beats_discomfort(make_state):
    world, state = make_state(humans=[[0.0, 2.1]], robot=[0.0, 0.0])
    _, rewards, _ = _run(world, state, [STAY])
    assert rewards == [0.0]


def test_total_reward_of_a_success_is_the_discounted_return(make_state):
    from elevnav.rollout import Episode
    from elevnav.world.scenarios import Scenario

    world, state = make_state()  # an empty cabin: straight in from (0, -3) takes 16 steps
    _, rewards, outs = _run(world, state, [UP] * 16)
    assert EVENTS[outs[-1].event[0]] == "success"
    t = 16 * 0.25
    assert rewards == [-0.01] * 15 + [10 + (9 - t) * 0.15]
    ep = Episode(index=0, scenario=Scenario(np.zeros((0, 2)), np.zeros(2)), rewards=rewards)
    d = world.cfg.discount
    assert d == 0.9**0.25
    assert ep.discounted_return(d) == pytest.approx(
        -0.01 * sum(d**k for k in range(15)) + 0.9 ** (t - 0.25) * (10 + (9 - t) * 0.15), abs=1e-12
    )
