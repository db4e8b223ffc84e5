"""The Gymnasium environments: API checks, determinism, the vector env and the lookahead."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import elevnav  # noqa: F401  (registers the env)
from elevnav.config import ConfigError
from elevnav.envs import ENV_ID, ElevatorEntryVectorEnv
from elevnav.world.scenarios import ScenarioError


def _rollout(env, seed, n_steps=120, action_seed=0):
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    trace = [obs["humans"].copy()]
    rewards = []
    for _ in range(n_steps):
        obs, r, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        trace.append(obs["humans"].copy())
        rewards.append(r)
        if term or trunc:
            obs, _ = env.reset()
            trace.append(obs["humans"].copy())
    return np.array(trace), np.array(rewards)


def test_check_env_passes():
    for kwargs in ({}, {"beep": False, "humans": 3}, {"preset": "metric", "humans": (2, 4)}):
        check_env(gym.make(ENV_ID, **kwargs).unwrapped, skip_render_check=True)


def test_spaces():
    env = gym.make(ENV_ID, humans=(5, 8), beep=True)
    assert env.action_space.n == 34
    assert env.observation_space["humans"].shape == (8, 7)
    assert gym.make(ENV_ID, beep=False).action_space.n == 17


def test_same_seed_same_trajectory():
    a = _rollout(gym.make(ENV_ID), seed=5)
    b = _rollout(gym.make(ENV_ID), seed=5)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    c = _rollout(gym.make(ENV_ID), seed=6)
    assert not np.array_equal(a[0][0], c[0][0])


def test_vector_env_matches_single_envs():
    n = 3
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, ElevatorEntryVectorEnv)
    singles = [gym.make(ENV_ID).unwrapped for _ in range(n)]
    obs_v, _ = venv.reset(seed=20)
    for i, e in enumerate(singles):
        e.reset(seed=20 + i)
    rng = np.random.default_rng(1)
    pending_reset = [False] * n
    for _ in range(80):
        actions = rng.integers(0, 34, n)
        obs_v, rew_v, term_v, trunc_v, _ = venv.step(actions)
        for i, env in enumerate(singles):
            if pending_reset[i]:  # NEXT_STEP autoreset: this step starts the next episode
                o, _ = env.reset()
                r, done = 0.0, False
            else:
                o, r, te, tr, _ = env.step(int(actions[i]))
                done = te or tr
            pending_reset[i] = done
            for key in ("robot", "humans", "mask"):
                np.testing.assert_array_equal(obs_v[key][i], o[key])
            assert rew_v[i] == r
    venv.close()


def test_lookahead_equals_stepping_each_action():
    env = gym.make(ENV_ID, humans=8).unwrapped
    env.reset(seed=3)
    for _ in range(3):
        env.step(21)  # beep on the way in, so the humans are moving
    state, world = env.state, env.world
    look = world.lookahead(state, 34)
    for a in range(34):
        nxt, out = world.step(state, np.array([a]))
        obs = world.observe(nxt)
        np.testing.assert_array_equal(look.robot[0, a], obs.robot[0])
        np.testing.assert_array_equal(look.humans[0, a], obs.humans[0])
        assert look.reward[0, a] == out.reward[0]
        assert look.event[0, a] == out.event[0]


def test_lookahead_with_a_visible_robot_and_a_batch():
    venv = ElevatorEntryVectorEnv(num_envs=4, robot_visible=True)
    venv.reset(seed=0)
    state, world = venv.state, venv.world
    look = world.lookahead(state, 34)
    actions = np.arange(4) * 7
    nxt, out = world.step(state, actions)
    obs = world.observe(nxt)
    for b, a in enumerate(actions):
        np.testing.assert_array_equal(look.humans[b, a], obs.humans[b])
        assert look.reward[b, a] == out.reward[b]


def test_explicit_scenario_and_options():
    env = gym.make(ENV_ID)
    sc = {"preset": "paper", "humans": [[0.0, 2.0], [2.5, 5.0]], "robot": [0.5, -2.0]}
    obs, info = env.reset(seed=0, options={"scenario": sc})
    assert obs["mask"].tolist() == [1, 1, 0, 0, 0, 0, 0, 0]
    np.testing.assert_allclose(obs["humans"][0, :2], [-0.5, 4.0])
    obs, _ = env.reset(seed=0, options={"humans": 6})
    assert obs["mask"].sum() == 6


def test_render_rgb_array():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(21)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 0
    env.close()


@pytest.mark.parametrize(
    "scenario, message",
    [
        ({"humans": [[0.0, 2.0], [0.5, 2.5]]}, "humans 0 and 1 stand too close"),
        ({"humans": [[3.5, 5.0]]}, "human 0 .* overlaps a wall"),
        ({"humans": [[0.0, 5.0]], "robot": [9.0, -2.0]}, "off the floor"),
        ({"humans": [[0.0, 5.0]], "robot": [0.0, 3.0]}, "past the goal"),
        ({"humans": [[0.0, 1.5]], "robot": [0.0, -0.2]}, "overlaps human 0"),
        ({"humans": [[0.0, 5.0]], "speed": 3}, "unknown key 'speed'"),
        ({"humans": [[0.0, "a"]]}, r"humans\[0\] must be a pair"),
        ({"preset": "metric", "humans": []}, "written for preset 'metric'"),
    ],
)
def test_bad_scenarios_are_named(scenario, message):
    env = gym.make(ENV_ID)
    with pytest.raises(ScenarioError, match=message):
        env.reset(seed=0, options={"scenario": scenario})


def test_bad_arguments_are_named():
    with pytest.raises(ConfigError, match="unknown key 'bogus'"):
        gym.make(ENV_ID, bogus=1)
    with pytest.raises(ConfigError, match="door_width"):
        gym.make(ENV_ID, door_width=-1.0)
    with pytest.raises(ConfigError, match="humans"):
        gym.make(ENV_ID, humans=(8, 5))
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action 40"):
        env.step(40)
    with pytest.raises(ValueError, match="unknown reset option 'crowd'"):
        env.reset(options={"crowd": 3})


def test_a_crowd_that_cannot_fit_fails_fast():
    env = gym.make(ENV_ID, humans=40, placement_tries=50)
    with pytest.raises(ScenarioError, match="could not place 40 humans"):
        env.reset(seed=0)


def test_env_inputs_that_must_be_refused():
    with pytest.raises(ValueError, match="beep = 'no' must be True or False"):
        gym.make("elevnav/ElevatorEntry-v0", beep="no")
    env = gym.make("elevnav/ElevatorEntry-v0", humans=0)
    obs, _ = env.reset(seed=0)
    assert obs["mask"].sum() == 0
    ended = False
    while not ended:
        _, _, terminated, truncated, _ = env.step(4)
        ended = terminated or truncated
    with pytest.raises(RuntimeError, match="episode has ended"):
        env.step(4)
    env.reset(seed=1)
    env.step(4)  # a reset starts stepping again
    with pytest.raises(ValueError, match="num_envs must be an int >= 1"):
        ElevatorEntryVectorEnv(num_envs=2.5)


def test_vector_env_reset_mask():
    venv = ElevatorEntryVectorEnv(num_envs=3, humans=5)
    first, _ = venv.reset(seed=0)
    for _ in range(3):
        venv.step(np.full(3, 4))
    with pytest.raises(ValueError, match=r"reset_mask must be a bool array of shape \(3,\)"):
        venv.reset(options={"reset_mask": np.array([True, False])})
    moved = venv.world.observe(venv.state).robot.copy()
    obs, _ = venv.reset(options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(obs["robot"][[0, 2]], moved[[0, 2]])
    assert not np.array_equal(obs["robot"][1], moved[1])
    np.testing.assert_array_equal(obs["robot"][1, 1:3], [0.0, 0.0])  # at rest again


@pytest.mark.parametrize("kinematics, width", [("holonomic", 8), ("unicycle", 10)])
def test_the_robot_may_observe_the_time_left(kinematics, width):
    timed = gym.make(ENV_ID, humans=6, kinematics=kinematics, observe_time=True).unwrapped
    plain = gym.make(ENV_ID, humans=6, kinematics=kinematics).unwrapped
    assert timed.observation_space["robot"].shape == (width,)
    obs, _ = timed.reset(seed=4)
    ref, _ = plain.reset(seed=4)
    assert obs["robot"][-1] == 1.0
    for k in range(1, 6):
        action = 21 if k == 2 else 3
        obs, *_ = timed.step(action)
        ref, *_ = plain.step(action)
        assert obs["robot"][-1] == np.float32((9.0 - 0.25 * k) / 9.0)
        np.testing.assert_array_equal(obs["robot"][:-1], ref["robot"])  # the rest unchanged
        np.testing.assert_array_equal(obs["humans"], ref["humans"])
    state, world = timed.state, timed.world
    look = world.lookahead(state, 34)
    for a in range(34):
        nxt, _ = world.step(state, np.array([a]))
        np.testing.assert_array_equal(look.robot[0, a], world.observe(nxt).robot[0])


def test_bad_env_arguments_are_named_and_an_env_deep_copies():
    import copy

    from elevnav.world.config import preset

    for kwargs, message in (
        (dict(humans=(True, 8)), "humans must be an int or a"),
        (dict(n_max=2.7), "n_max = 2.7 must be an int"),
        (dict(config="paper"), "config must be a WorldConfig"),
        (dict(config=preset("metric"), preset="metric"), "not both"),
    ):
        with pytest.raises(ConfigError, match=message):
            gym.make(ENV_ID, **kwargs)
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    twin = copy.deepcopy(env)
    a, b = env.step(3)[0], twin.step(3)[0]
    assert all(np.array_equal(a[k], b[k]) for k in a)
