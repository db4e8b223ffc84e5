"""The differential-drive (unicycle) robot: its moves, its heading, and everything on top."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from test_train import TINY

import elevnav  # noqa: F401  (registers the env)
from elevnav.evaluation import evaluate
from elevnav.models import load_policy
from elevnav.policies import make_policy
from elevnav.train import load_train_config, train
from elevnav.world.config import ConfigError, preset
from elevnav.world.dynamics import World, robot_features
from elevnav.world.geometry import STAY, unicycle_moves
from elevnav.world.scenarios import Scenario, random_scenario

UNICYCLE = preset("paper", kinematics="unicycle")


def _alone(cfg=UNICYCLE, heading=None):
    world = World(cfg)
    state = world.initial_state(
        [Scenario(np.zeros((0, 2)), np.array(cfg.robot_start))], 1, [np.random.default_rng(0)]
    )
    if heading is not None:
        state.robot_heading[:] = heading
    return world, state


def test_the_move_table():
    moves = unicycle_moves(0.26, 1.82)
    assert moves.shape == (17, 2)
    np.testing.assert_array_equal(moves[3], [0.26, 0.0])  # straight on
    np.testing.assert_array_equal(moves[10], [0.13, 0.0])  # straight on at half speed
    np.testing.assert_array_equal(moves[[0, 6]], [[0.26, -1.82], [0.26, 1.82]])
    np.testing.assert_array_equal(moves[[14, 15]], [[0.0, -1.82], [0.0, 1.82]])
    np.testing.assert_array_equal(moves[STAY], [0.0, 0.0])
    assert np.all(moves[:, 0] >= 0)  # never backward


def test_a_step_turns_then_drives_along_the_new_heading():
    world, state = _alone()
    dt, v, w = UNICYCLE.time_step, UNICYCLE.robot_v_pref, UNICYCLE.robot_turn_rate
    new, _ = world.step(state, np.array([6]))  # full speed, hardest left turn
    heading = math.pi / 2 + w * dt
    assert new.robot_heading[0] == pytest.approx(heading, abs=1e-15)
    want = np.array(UNICYCLE.robot_start) + v * dt * np.array(
        [math.cos(heading), math.sin(heading)]
    )
    np.testing.assert_allclose(new.robot_pos[0], want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        new.robot_vel[0], v * np.array([math.cos(heading), math.sin(heading)])
    )
    spun, out = world.step(new, np.array([14]))  # turn right on the spot
    np.testing.assert_array_equal(spun.robot_pos, new.robot_pos)
    assert spun.robot_heading[0] == pytest.approx(math.pi / 2, abs=1e-15)
    assert out.terms[0, 3] == 0.0 and out.reward[0] == 0.0  # counts as standing


def test_it_cannot_step_sideways():
    world, state = _alone()  # facing the door, +y
    reach, _ = world.motion(np.repeat(state.robot_heading, 17), np.arange(17))
    # The holonomic robot's move 0 drives along +x at full speed; no unicycle move gets
    # further sideways than the hardest turn's sin(0.455) of v_pref.
    assert np.abs(reach[:, 0]).max() == pytest.approx(math.sin(1.82 * 0.25))
    assert np.all(reach[:, 1] >= 0)


def test_the_heading_wraps_and_is_observed():
    world, state = _alone(heading=math.pi - 0.1)
    new, _ = world.step(state, np.array([15]))  # +0.455 rad: past pi
    assert -math.pi <= new.robot_heading[0] < 0
    obs = world.observe(new)
    assert obs.robot.shape == (1, 9)
    assert robot_features(UNICYCLE)[7:] == ("cos_heading", "sin_heading")
    np.testing.assert_allclose(
        obs.robot[0, 7:],
        [math.cos(new.robot_heading[0]), math.sin(new.robot_heading[0])],
        atol=1e-7,
    )
    assert World(preset("paper")).observe(new).robot.shape == (1, 7)


def test_a_holonomic_robot_faces_where_it_moves():
    world, state = _alone(preset("paper"))
    assert state.robot_heading[0] == pytest.approx(math.pi / 2)
    new, _ = world.step(state, np.array([0]))  # +x
    assert new.robot_heading[0] == 0.0
    still, _ = world.step(new, np.array([STAY]))
    assert still.robot_heading[0] == 0.0


def test_velocities_are_for_holonomic_robots_only():
    world, state = _alone()
    with pytest.raises(ValueError, match="unicycle robot drives only its moves"):
        world.step_velocity(state, np.zeros((1, 2)), np.zeros(1, bool))


def test_bad_kinematics_are_named():
    with pytest.raises(ConfigError, match="kinematics = 'tank' must be one of"):
        preset("paper", kinematics="tank")
    with pytest.raises(ConfigError, match="robot_turn_rate = 0"):
        preset("paper", robot_turn_rate=0)


@pytest.mark.parametrize("name", ["orca", "orca-beep"])
def test_the_orca_baselines_drive_unicycle_moves(name):
    policy = make_policy(name)
    world = World(UNICYCLE)
    rng = np.random.default_rng(3)
    scs = [random_scenario(UNICYCLE, 6, rng) for _ in range(8)]
    state = world.initial_state(scs, 6, [np.random.default_rng(i) for i in range(8)])
    for _ in range(6):
        decision = policy.act(world, state)
        assert np.all(decision.action >= 0)
        np.testing.assert_array_equal(decision.beep, decision.action >= 17)
        np.testing.assert_array_equal(
            decision.velocity, world.motion(state.robot_heading, decision.action)[0]
        )
        state, _ = world.step(state, decision.action)
    result = evaluate(policy, UNICYCLE, [5], 40, 0, progress=False)[0]
    assert result.success + result.collision + result.timeout == pytest.approx(1.0)
    assert result.success > 0.3


def test_the_env_observes_nine_robot_features():
    env = gym.make("elevnav/ElevatorEntry-v0", humans=5, kinematics="unicycle")
    obs, _ = env.reset(seed=0)
    assert env.observation_space["robot"].shape == (9,)
    assert obs["robot"].shape == (9,)
    assert env.observation_space.contains(obs)
    obs, *_ = env.step(6)
    assert env.observation_space.contains(obs)


def test_training_a_unicycle_robot_fused(tmp_path):
    cfg = load_train_config("navformer-beep", [*TINY, "world.kinematics=unicycle"])
    run = train(cfg, tmp_path, progress=False)
    policy, world = load_policy(run / "final.zip")
    assert world.kinematics == "unicycle"
    assert policy.net.robot_in == 9
    result = evaluate(policy, world, [5], 8, 0, progress=False)[0]
    assert result.success + result.collision + result.timeout == pytest.approx(1.0)


def test_render_draws_a_unicycle_episode(tmp_path):
    from elevnav.cli import main

    out = tmp_path / "case"
    args = ["render", "orca-beep", "--preset", "metric", "--out", str(out), "--no-animation"]
    assert main(args) == 0
    assert (tmp_path / "case.png").stat().st_size > 0
    env = gym.make("elevnav/ElevatorEntry-v0", preset="metric", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(6)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3


@pytest.mark.parametrize("step_model", ["turn-then-drive", "arc"])
def test_step_unicycle_drives_any_command_as_step_drives_a_move(step_model):
    """A move's own (speed, turn rate) steps bit for bit as the move; a command between
    moves (a smoothed one) moves the robot between them."""
    cfg = preset("metric", unicycle_step=step_model)
    world = World(cfg)
    rng = np.random.default_rng(0)
    state = world.initial_state([random_scenario(cfg, 2, rng)], 2, [rng])
    for move in (0, 3, 9, 15, 16):
        a, out_a = world.step(state, np.array([move]))
        b, out_b = world.step_unicycle(state, world.moves[move][None], np.array([False]))
        np.testing.assert_array_equal(a.robot_pos, b.robot_pos)
        np.testing.assert_array_equal(a.robot_heading, b.robot_heading)
        assert out_a.reward[0] == out_b.reward[0]
    half = world.step_unicycle(state, np.array([[0.13, 0.0]]), np.array([False]))[0]
    full = world.step(state, np.array([3]))[0]
    travelled = np.hypot(*(half.robot_pos[0] - state.robot_pos[0]))
    assert travelled == pytest.approx(np.hypot(*(full.robot_pos[0] - state.robot_pos[0])) / 2)
    with pytest.raises(ValueError, match="finite"):
        world.step_unicycle(state, np.array([[np.nan, 0.0]]), np.array([False]))
