"""The metric world (the paper's real elevator) and the blocked-door flood fill."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import elevnav  # noqa: F401  (registers the env)
from elevnav.cli import main
from elevnav.train import load_train_config
from elevnav.world.config import preset
from elevnav.world.reach import blocked_fraction, door_blocked
from elevnav.world.scenarios import Scenario

METRIC = preset("metric")


def _scene(cfg, humans):
    return Scenario(np.array(humans, dtype=float).reshape(-1, 2), np.array(cfg.robot_start))


def test_the_metric_preset_is_a_turtlebot_in_the_real_elevator():
    assert (METRIC.cabin_width, METRIC.cabin_depth, METRIC.door_width) == (1.5, 2.0, 0.9)
    assert METRIC.kinematics == "unicycle"
    assert (METRIC.robot_v_pref, METRIC.robot_turn_rate, METRIC.robot_radius) == (0.26, 1.82, 0.2)
    assert METRIC.crowd == (1, 4)
    # The paper's discount per step, in metres and seconds.
    assert METRIC.discount == pytest.approx(preset("paper").discount, abs=1e-4)


def test_an_empty_cabin_is_open_and_a_row_at_the_door_blocks_it():
    paper = preset("paper")
    assert not door_blocked(paper, _scene(paper, []))
    row = [[-3.0, 1.2], [-1.0, 1.2], [1.0, 1.2], [3.0, 1.2]]  # shoulder to shoulder
    assert door_blocked(paper, _scene(paper, row))
    assert not door_blocked(paper, _scene(paper, row[:3]))  # a gap of 2 at x = 3
    # The metric door is 0.9 m wide: one person in its middle leaves 0.2 m either side of a
    # robot 0.4 m wide; the same person at the side leaves 0.4 m and the way is open.
    assert door_blocked(METRIC, _scene(METRIC, [[0.0, 0.3]]))
    assert not door_blocked(METRIC, _scene(METRIC, [[0.45, 0.3]]))
    # Standing deep in the cabin, behind the goal line, blocks nothing.
    assert not door_blocked(METRIC, _scene(METRIC, [[0.0, 1.5]]))


def _blocked_by_definition(cfg, humans, robot, resolution=0.05):
    """The flood fill spelled out on whole arrays: every cell against every human and wall,
    grown one ring at a time until it stops."""
    from elevnav.world.geometry import robot_walls

    r, h = cfg.robot_radius, resolution * cfg.robot_radius
    xs = np.arange(-cfg.cabin_width / 2 + r, cfg.cabin_width / 2 - r + h / 2, h)
    ys = np.arange(-cfg.hall_depth, cfg.goal_y + 2 * h, h)
    px, py = np.meshgrid(xs, ys, indexing="ij")
    free = np.ones(px.shape, bool)
    for (ax, ay), (bx, by) in robot_walls(cfg):
        ex, ey = bx - ax, by - ay
        t = np.clip(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        free &= np.hypot(px - ax - t * ex, py - ay - t * ey) >= r
    for x, y in humans:
        free &= np.hypot(px - x, py - y) >= cfg.human_radius + r
    reach = np.zeros_like(free)
    reach[np.argmin(np.abs(xs - robot[0])), np.argmin(np.abs(ys - robot[1]))] = True
    reach &= free
    while True:
        grown = reach.copy()
        grown[1:] |= reach[:-1]
        grown[:-1] |= reach[1:]
        grown[:, 1:] |= reach[:, :-1]
        grown[:, :-1] |= reach[:, 1:]
        grown &= free
        if np.array_equal(grown, reach):
            return not reach[:, ys >= cfg.goal_y - 1e-9].any()
        reach = grown


@pytest.mark.parametrize(
    "name, placement", [("paper", "uniform"), ("paper", "door"), ("metric", "uniform")]
)
def test_the_flood_fill_answers_as_its_definition(name, placement):
    from elevnav.world.reach import way_blocked, ways_blocked
    from elevnav.world.scenarios import random_scenario

    cfg = preset(name, placement=placement)
    rng = np.random.default_rng(7)
    n = cfg.crowd[1]
    answers, humans, mask, robots = [], np.zeros((120, n, 2)), np.zeros((120, n), bool), []
    for k in range(120):
        sc = random_scenario(cfg, n - k % 3, rng)
        robot = sc.robot + rng.uniform(-1.0, 1.0, 2) * (k % 2)  # the start, or near it
        answers.append(way_blocked(cfg, sc.humans, robot))
        assert answers[-1] == _blocked_by_definition(cfg, sc.humans, robot), k
        humans[k, : len(sc.humans)], mask[k, : len(sc.humans)] = sc.humans, True
        humans[k, len(sc.humans) :] = sc.robot  # absent humans block nothing wherever they are
        robots.append(robot)
    assert 0 < sum(answers) < len(answers)  # both answers were checked
    assert ways_blocked(cfg, humans, mask, np.array(robots)).tolist() == answers  # one batch


def test_the_clearance_is_the_widest_margin_the_gap_between_two_humans_leaves():
    from elevnav.world.reach import way_clearances

    cfg = preset("paper")  # robot and humans of radius 1, the robot's x within -3..3
    half_gaps = np.array([1.9, 2.2, 2.45, 2.8, 3.05])  # humans at (+-g, -1), the way between
    humans = np.stack([np.stack([-half_gaps, np.full(5, -1.0)], 1)] * 2, 1)
    humans[:, 1, 0] *= -1
    robots = np.tile(cfg.robot_start, (5, 1))
    got = way_clearances(cfg, humans, np.ones((5, 2), bool), robots, (0.1, 0.25, 0.5, 1.0))
    # free with margin m while g - (1 + m) >= 1: m <= g - 2; blocked without one at g < 2
    assert got.tolist() == [-1.0, 0.1, 0.25, 0.5, 1.0]


def test_the_blocked_fraction_grows_with_the_crowd_and_is_deterministic():
    few, many = (blocked_fraction(METRIC, n, 60, seed=3) for n in (1, 4))
    assert few < many
    assert blocked_fraction(METRIC, 4, 60, seed=3) == many


def test_the_crowd_sets_the_defaults(capsys, tmp_path):
    cfg = load_train_config("metric-navformer-beep")
    assert (cfg.humans_min, cfg.humans_max, cfg.val_humans) == (1, 4, 4)
    assert (
        load_train_config("metric-navformer-beep", ["humans_max=3", "val_humans=3"]).humans_max == 3
    )
    paper = load_train_config("navformer-beep")
    assert (paper.humans_min, paper.humans_max, paper.val_humans) == (5, 8, 8)
    env = gym.make("elevnav/ElevatorEntry-v0", preset="metric")
    assert env.unwrapped._ep.humans == (1, 4)
    out = tmp_path / "orca.json"
    args = ["evaluate", "orca", "--episodes", "2", "--quiet", "--json", str(out)]
    assert main(args) == 0
    assert [r["humans"] for r in json.loads(out.read_text())["results"]] == [5, 6, 7, 8]
    assert main([*args, "--preset", "metric"]) == 0
    assert [r["humans"] for r in json.loads(out.read_text())["results"]] == [1, 2, 3, 4]
    assert main(["evaluate", "models/sarl.zip", "--preset", "metric", "--quiet"]) == 2
    assert "brings its own world" in capsys.readouterr().err
