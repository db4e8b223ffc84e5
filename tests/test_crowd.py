"""Humans' response to the beep: geometry, models, compliance and delay."""

from __future__ import annotations

import numpy as np
import pytest

from elevnav.config import ConfigError
from elevnav.world.config import preset
from elevnav.world.crowd import RESPONSES, response_code

UP, STAY, BEEP = 4, 16, 17


def _steps(world, state, action, n):
    for _ in range(n):
        state, _ = world.step(state, np.array([action]))
    return state


def test_human_ahead_moves_sideways_and_one_outside_the_corridor_stays(make_state):
    # Robot at (0, -1) heading +y; human 0 straight ahead, human 1 beside the corridor.
    world, state = make_state(humans=[[0.3, 1.6], [-3.0, 4.0]], robot=[0.0, -1.0])
    after = _steps(world, state, UP + BEEP, 1)
    # Goal: perpendicular to the heading (x only), just clear of the corridor.
    goal = after.human_goal[0, 0]
    assert goal[1] == pytest.approx(1.6, abs=1e-12)
    assert goal[0] == pytest.approx(1.0 + 1.0 + 0.2, abs=1e-12)
    moved = after.human_pos[0, 0] - state.human_pos[0, 0]
    assert moved[0] > 0.1 and moved[1] == 0.0
    np.testing.assert_array_equal(after.human_pos[0, 1], [-3.0, 4.0])
    np.testing.assert_array_equal(after.human_goal[0, 1], [-3.0, 4.0])
    # It keeps the new goal: later steps without a beep carry on toward it.
    # (ORCA's 5 s obstacle horizon slows it as it nears the side wall.)
    later = _steps(world, after, STAY, 30)
    assert later.human_pos[0, 0, 0] == pytest.approx(2.2, abs=1e-2)


def test_sideways_is_perpendicular_to_a_diagonal_heading(make_state):
    world, state = make_state(humans=[[0.0, 3.5]], robot=[-1.5, 0.0], cabin_depth=12.0)
    move = 3  # heading 3 pi / 8
    after = _steps(world, state, move + BEEP, 1)
    u = np.array([np.cos(3 * np.pi / 8), np.sin(3 * np.pi / 8)])
    shift = after.human_goal[0, 0] - state.human_pos[0, 0]
    assert abs(shift @ u) < 1e-12 and np.linalg.norm(shift) > 0


def test_no_beep_no_motion(make_state):
    world, state = make_state(humans=[[0.3, 1.6]], robot=[0.0, -1.0])
    after = _steps(world, state, UP, 5)
    np.testing.assert_array_equal(after.human_pos[0, 0], [0.3, 1.6])


def test_out_of_hearing_range(make_state):
    world, state = make_state(humans=[[0.0, 6.0]], robot=[0.0, -1.0])
    after = _steps(world, state, STAY + BEEP, 1)
    np.testing.assert_array_equal(after.human_goal[0, 0], [0.0, 6.0])


def test_radial_pushes_away(make_state):
    world, state = make_state(humans=[[1.0, 1.5]], robot=[0.0, -1.0], response="radial")
    after = _steps(world, state, STAY + BEEP, 1)
    away = np.array([1.0, 2.5]) / np.hypot(1.0, 2.5)
    np.testing.assert_allclose(after.human_vel[0, 0], away, atol=1e-6)
    later = _steps(world, after, STAY, 5)  # it stays where it was pushed
    np.testing.assert_allclose(later.human_pos[0, 0], after.human_pos[0, 0], atol=1e-6)


def test_none_model_ignores_beeps(make_state):
    world, state = make_state(humans=[[0.3, 1.6]], robot=[0.0, -1.0], response="none")
    after = _steps(world, state, UP + BEEP, 3)
    np.testing.assert_array_equal(after.human_pos[0, 0], [0.3, 1.6])


def test_compliance_zero_ignores_beeps(make_state):
    world, state = make_state(humans=[[0.3, 1.6]], robot=[0.0, -1.0], compliance=0.0)
    after = _steps(world, state, UP + BEEP, 3)
    np.testing.assert_array_equal(after.human_pos[0, 0], [0.3, 1.6])


def test_reaction_delay(make_state):
    world, state = make_state(humans=[[0.3, 1.6]], robot=[0.0, -1.0], reaction_delay=0.5)
    s1 = _steps(world, state, STAY + BEEP, 1)
    s2 = _steps(world, s1, STAY, 1)
    np.testing.assert_array_equal(s2.human_pos[0, 0], [0.3, 1.6])  # still waiting at t = 0.25
    s3 = _steps(world, s2, STAY, 1)  # reacts at t = 0.5
    assert s3.human_pos[0, 0, 0] > 0.3


def test_a_later_beep_does_not_restart_a_pending_response(make_state):
    # Beeping every step with a 1 s delay: the first beep's response comes at t = 1 s.
    world, state = make_state(humans=[[0.3, 1.6]], robot=[0.0, -1.0], reaction_delay=1.0)
    s = _steps(world, state, STAY + BEEP, 4)
    np.testing.assert_array_equal(s.human_pos[0, 0], [0.3, 1.6])
    assert s.react_at[0, 0] == 1.0
    s = _steps(world, s, STAY + BEEP, 1)  # the step from t = 1 s
    assert s.human_pos[0, 0, 0] > 0.3 and s.react_at[0, 0] == -np.inf


def test_response_models_are_the_three_the_kernel_knows():
    assert RESPONSES == ("none", "lateral", "radial")
    assert [response_code(n) for n in RESPONSES] == [0, 1, 2]
    with pytest.raises(ValueError, match="unknown response model 'shout'"):
        response_code("shout")
    with pytest.raises(ConfigError, match="response = 'shout' must be one of"):
        preset("paper", response="shout")


def test_a_yielding_human_steps_aside_without_creeping():
    from elevnav.bench.world import step_aside_times as clear_time
    from elevnav.world.dynamics import World

    paper, _, _ = clear_time(World(preset("paper", yield_time_horizon_obst=None)), 0.0)
    quick, arrived, xs = clear_time(World(preset("paper")), 0.0)  # people step aside: 0.5
    assert paper == 5.75  # the paper's 5 s wall horizon: it creeps toward the side wall
    assert quick == 2.0 and arrived == 2.25  # (r_i + r) / v_max: as fast as it can walk
    assert xs[:4] == pytest.approx([0.25, 0.5, 0.75, 1.0])


def test_door_turners_walk_to_the_door_when_the_robot_arrives(make_state):
    # Everyone turns (door_turn = 1): nothing moves until the robot's front reaches the door.
    world, state = make_state(
        humans=[[2.0, 6.0], [-2.5, 9.0]], robot=[0.0, -3.0], door_turn=1.0, door_width=6.0
    )
    np.testing.assert_array_equal(state.pending[0, :2], [[2.0, 1.0], [-2.0, 1.0]])
    assert np.isnan(state.react_at[0, :2]).all()
    s = _steps(world, state, UP, 8)  # 0.25 a step: the robot's front reaches y = 0
    np.testing.assert_array_equal(s.human_pos[0, :2], [[2.0, 6.0], [-2.5, 9.0]])
    s = _steps(world, s, STAY, 1)  # arrived (y + r >= 0) at the start of this step
    np.testing.assert_array_equal(s.human_goal[0, :2], [[2.0, 1.0], [-2.0, 1.0]])
    assert s.human_pos[0, 0, 1] < 6.0 and s.react_at[0, 0] == np.inf
    # A beep asks a door-turner aside like anyone: its turn is forgotten.
    world, state = make_state(humans=[[0.3, 1.6]], robot=[0.0, -1.0], door_turn=1.0)
    s = _steps(world, state, UP + BEEP, 1)
    assert s.react_at[0, 0] == -np.inf and s.human_goal[0, 0, 0] > 1.0
