"""The exit task: the robot starts in the cabin among people and gets out past the door line."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

from elevnav.config import ConfigError
from elevnav.evaluation import evaluate
from elevnav.models import load_model, save_model
from elevnav.policies import OrcaBeepPolicy
from elevnav.robot import Navigator
from elevnav.rollout import run_episodes
from elevnav.world.config import preset
from elevnav.world.dynamics import SUCCESS, World
from elevnav.world.geometry import action_velocities
from elevnav.world.scenarios import Scenario, random_scenario, validate_scenario

ROOT = Path(__file__).resolve().parents[1]


def test_an_exit_mirrors_the_entry_in_the_door_line():
    entry, out = preset("paper"), preset("paper", task="exit")
    assert (out.start, out.goal_y, out.goal_dir) == ((0.0, 3.0), -1.0, -1.0)
    assert out.start_heading == pytest.approx(-math.pi / 2)
    assert (entry.start, entry.goal_y, entry.start_heading) == ((0.0, -3.0), 1.0, math.pi / 2)
    assert preset("metric", task="exit").start == (0.0, 0.6)
    assert preset("paper", task="exit", exit_start=(1.0, 10.8)).start == (1.0, 10.8)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"task": "leave"}, "WorldConfig.task"),
        ({"task": "exit", "door_turn": 0.5}, "WorldConfig.door_turn.*judges the way in"),
        ({"task": "exit", "reward_beep_free": -1.0}, "WorldConfig.reward_beep_free"),
        ({"task": "exit", "exit_start": (0.0, -2.0)}, "exit_start.*past the goal line"),
        ({"task": "exit", "exit_start": (0.0, 11.5)}, "exit_start.*off the floor"),
    ],
)
def test_bad_exit_settings_are_named(overrides, message):
    with pytest.raises(ConfigError, match=message):
        preset("paper", **overrides)


def test_driving_straight_out_of_an_empty_cabin_succeeds_on_time():
    """From (0, 3), 4 units from the goal line y = -1 at v_pref 1 and 0.25 s steps: out after
    16 steps, rewarded 10 + (9 - 4) x 0.15 on the last."""
    cfg = preset("paper", task="exit")
    world = World(cfg)
    state = world.initial_state(
        [Scenario(np.zeros((0, 2)), np.array(cfg.start))], 1, [np.random.default_rng(0)]
    )
    down = int(np.argmin(action_velocities(1.0)[:, 1]))  # heading -y
    for k in range(16):
        state, out = world.step(state, np.array([down]))
        assert (out.event[0] == SUCCESS) == (k == 15)
    assert out.reward[0] == pytest.approx(10.0 + 5.0 * 0.15)
    assert state.robot_pos[0, 1] == pytest.approx(-1.0)


@pytest.mark.parametrize("placement", ["uniform", "door"])
def test_random_exit_crowds_keep_clear_of_the_robot(placement):
    cfg = preset("paper", task="exit", placement=placement)
    for seed in range(100):
        sc = random_scenario(cfg, 8, np.random.default_rng(seed))
        validate_scenario(sc, cfg)  # no human on the robot (nor on each other, nor a wall)
        gap = np.linalg.norm(sc.humans - sc.robot, axis=1) - cfg.human_radius - cfg.robot_radius
        assert gap.min() >= cfg.safety_space - 1e-9


def test_the_way_in_is_not_judged_for_an_exit():
    """The flood fill (the beep gate's, reward_beep_free's) samples the way in only."""
    from elevnav.world.reach import ways_blocked

    cfg = preset("paper", task="exit")
    with pytest.raises(ValueError, match="judges the way in"):
        ways_blocked(cfg, np.zeros((1, 0, 2)), np.zeros((1, 0), bool), np.array([cfg.start]))


def test_the_exit_configs_are_their_entry_recipes_on_the_exit():
    """exit-X trains what X trains (the shipped recipe) but for the task (and the seed)."""
    from elevnav.config import to_dict
    from elevnav.train import load_train_config

    for entry, out in (
        ("navformer-beep", "exit-navformer-beep"),
        ("metric-navformer-beep", "metric-exit-navformer-beep"),
        ("navformer", "exit-navformer"),
        ("metric-navformer", "metric-exit-navformer"),
    ):
        a, b = to_dict(load_train_config(entry)), to_dict(load_train_config(out))
        assert {k for k in a if a[k] != b[k]} <= {"name", "seed", "world"}, out
        assert {k for k in a["world"] if a["world"][k] != b["world"][k]} == {"task"}, out
    # With people waiting outside: the same, on scenes two people larger.
    a = to_dict(load_train_config("exit-navformer-beep"))
    b = to_dict(load_train_config("exit-landing-navformer-beep"))
    sizes = {"humans_min", "humans_max", "val_humans"}
    assert {k for k in a if a[k] != b[k]} - {"seed"} == {"name", "world"} | sizes
    assert (b["humans_min"], b["val_humans"], b["world"]["crowd"]) == (7, 10, [7, 10])
    assert {k for k in a["world"] if a["world"][k] != b["world"][k]} == {"landing_humans", "crowd"}


def test_the_orca_baselines_get_out_and_repeat_their_numbers():
    cfg = preset("paper", task="exit", placement="door")
    plain, beep = (evaluate(p, cfg, [8], 30, 0, progress=False)[0] for p in ("orca", "orca-beep"))
    assert beep.success > plain.success and beep.beeps > 0 and plain.beeps == 0
    assert evaluate("orca-beep", cfg, [8], 30, 0, progress=False)[0] == beep


def test_the_exit_env_is_registered():
    env = gym.make("elevnav/ElevatorExit-v0", preset="metric")
    obs, _ = env.reset(seed=0)
    assert env.unwrapped.cfg.task == "exit"
    assert obs["robot"][0] == pytest.approx(0.8)  # |0.6 - (-0.2)|: the way out


def test_a_navigator_for_an_exit_model_says_it_is_exiting_then_outside(tmp_path):
    net, meta = load_model(ROOT / "models/metric/navformer-beep.zip")
    world = replace(preset("metric"), task="exit")
    path = tmp_path / "exit.zip"
    save_model(path, net, meta["network"], meta.get("network_kwargs", {}), meta["n_actions"], world)
    nav = Navigator.load(path)
    people = np.array([[0.3, 1.2, 0.0, 0.0, 0.25]])
    cmd = nav.decide((0.0, 0.6, -math.pi / 2), (0.0, 0.0), people, stamp=0.0)
    assert cmd.status == "exiting" and cmd.action >= 0
    out = nav.decide((0.0, -0.3, -math.pi / 2), (0.0, 0.0), people, stamp=0.25)
    assert (out.status, out.linear, out.beep) == ("outside", 0.0, False)


LANDING = {"task": "exit", "landing_humans": 2, "crowd": (7, 10)}


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"landing_humans": 2}, "landing_humans.*needs task = 'exit'"),
        (LANDING | {"landing_humans": -1}, "landing_humans.*>= 0"),
        (LANDING | {"human_motion": "social-force"}, "landing_humans.*human_motion"),
        (LANDING | {"crowd": (1, 10)}, "crowd.*landing_humans"),
    ],
)
def test_bad_landing_settings_are_named(overrides, message):
    with pytest.raises(ConfigError, match=message):
        preset("paper", **overrides)


@pytest.mark.parametrize("name", ["paper", "metric"])
def test_people_wait_on_the_landing_in_front_of_the_door(name):
    cfg = preset(name, **LANDING)
    r, s, half = cfg.human_radius, cfg.safety_space, cfg.door_width / 2
    for seed in range(100):
        sc = random_scenario(cfg, 6, np.random.default_rng(seed))
        validate_scenario(sc, cfg)
        inside, outside = sc.humans[:4], sc.humans[4:]
        assert (inside[:, 1] >= r + s - 1e-9).all()
        assert (outside[:, 1] <= -r - s + 1e-9).all() and (outside[:, 1] >= -cfg.door_zone).all()
        assert (np.abs(outside[:, 0]) <= half + 1e-9).all()
    with pytest.raises(ValueError, match="cannot include the landing_humans = 2"):
        random_scenario(cfg, 1, np.random.default_rng(0))
    # Without people outside, a scene's draws are an exit's as before, number for number.
    plain = random_scenario(preset(name, task="exit"), 4, np.random.default_rng(7))
    none_out = random_scenario(
        preset(name, task="exit", landing_humans=0), 4, np.random.default_rng(7)
    )
    assert np.array_equal(plain.humans, none_out.humans)


def test_an_entry_scenario_refuses_people_on_the_landing_and_an_exit_takes_them():
    humans = np.array([[0.0, 3.0], [2.0, -2.0]])
    sc = Scenario(humans, np.array([0.0, -3.0]))
    with pytest.raises(ValueError, match=r"human 1 .* in the cabin needs"):
        validate_scenario(sc, preset("paper"))
    validate_scenario(Scenario(humans, np.array([-2.0, 6.0])), preset("paper", task="exit"))
    far = Scenario(np.array([[0.0, -5.5]]), np.array([0.0, 6.0]))
    with pytest.raises(ValueError, match=r"human 0 .* on the landing needs"):
        validate_scenario(far, preset("paper", task="exit"))


def test_people_outside_stay_outside_and_step_aside_when_the_robot_beeps():
    """Everyone keeps to their side of the door line through whole episodes of the rule-based
    beep; the person waiting dead ahead of the door steps aside once beeped at, and the robot
    gets out past them."""
    cfg = preset("paper", **LANDING)
    sc = Scenario(np.array([[3.0, 6.0], [0.0, -1.5]]), np.array(cfg.start))
    validate_scenario(sc, cfg)
    (ep,) = run_episodes(
        World(cfg), OrcaBeepPolicy(), [0], 0, "test", (2, 2), 2, record=True, scenarios=[sc]
    )
    pos = np.array(ep.positions)[:, 1:]  # (steps + 1, humans, 2), the robot's row dropped
    assert (pos[:, 0, 1] >= cfg.human_radius - 1e-9).all()  # inside, inside
    assert (pos[:, 1, 1] <= -cfg.human_radius + 1e-9).all()  # outside, outside
    assert ep.event == "success" and ep.beeps > 0
    assert abs(pos[-1, 1, 0]) > 1.0  # off the door's middle, where it stood


def test_a_navigator_for_an_exit_model_counts_the_people_waiting_outside(tmp_path):
    net, meta = load_model(ROOT / "models/metric/navformer-beep.zip")
    path = tmp_path / "exit.zip"
    world = replace(preset("metric"), task="exit")
    save_model(path, net, meta["network"], meta.get("network_kwargs", {}), meta["n_actions"], world)
    people = np.array([[0.3, 1.2, 0.0, 0.0, 0.25], [0.0, -0.5, 0.0, 0.0, 0.25]])
    cmd = Navigator.load(path).decide((0.0, 0.6, -math.pi / 2), (0.0, 0.0), people, stamp=0.0)
    assert cmd.ignored == 0  # the one on the landing is part of its decision
    entry = Navigator.load(ROOT / "models/metric/navformer-beep.zip")
    cmd = entry.decide((0.0, -0.6, math.pi / 2), (0.0, 0.0), people, stamp=0.0)
    assert cmd.ignored == 1  # an entry model knows only the cabin


def test_a_ride_gets_in_changes_the_crowd_at_the_floor_and_gets_out(tmp_path):
    """The rule-based beep both ways: the people who stay stand where the way in left them,
    those who got in stand in the cabin, two wait outside; the way out starts where the way in
    ended; the same seed rides the same ride; the animation plays one way after the other."""
    from elevnav.demo import ride
    from elevnav.viz.trajectory import animate

    entry_cfg, exit_cfg = preset("paper"), preset("paper", **LANDING)
    r = ride(OrcaBeepPolicy(), entry_cfg, OrcaBeepPolicy(), exit_cfg, 8, seed=0)
    assert r.entry.event == "success" and r.waiting == 2 and 0 <= r.got_in <= 2
    end = np.asarray(r.entry.positions[-1])
    assert r.exit_cfg.start == (end[0, 0], end[0, 1])
    start = np.asarray(r.exit.positions[0])
    assert np.allclose(start[0], end[0])
    people = start[1:]
    kept = 8 - r.left
    assert len(people) == kept + r.got_in + 2
    for p in people[:kept]:  # each stayer where it stood
        assert np.min(np.linalg.norm(end[1:] - p, axis=1)) == 0.0
    assert (people[kept : kept + r.got_in, 1] > 0).all() and (people[-2:, 1] < 0).all()
    again = ride(OrcaBeepPolicy(), entry_cfg, OrcaBeepPolicy(), exit_cfg, 8, seed=0)
    assert np.array_equal(np.asarray(again.exit.positions), np.asarray(r.exit.positions))
    gif = animate(tmp_path / "ride.gif", entry_cfg, {"in": r.entry, "out": r.exit}, one_by_one=True)
    with Image.open(gif) as im:
        assert im.n_frames == len(r.entry.positions) + len(r.exit.positions)
