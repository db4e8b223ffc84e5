"""The batched ORCA kernel against RVO2 itself (pyrvo): bit-identical velocities."""

from __future__ import annotations

import numpy as np
import pytest

from elevnav.world.config import preset
from elevnav.world.geometry import human_walls
from elevnav.world.orca import OrcaParams, build_obstacles, compute_velocities

pytest.importorskip("pyrvo")
from elevnav.bench.pyrvo import PyrvoScenes  # noqa: E402

CABIN = human_walls(preset("paper"))


def _compare(rng, walls, n_scenes, n_agents, params, spread=6.0):
    radii = rng.uniform(0.2, 1.2, (n_scenes, n_agents))
    speeds = rng.uniform(0.3, 2.0, (n_scenes, n_agents))
    ref = PyrvoScenes(n_scenes, n_agents, walls, params, radii, speeds)
    mismatches = 0
    for _ in range(5):
        pos = rng.uniform(-spread, spread, (n_scenes, n_agents, 2))
        vel = rng.normal(0.0, 0.8, pos.shape)
        pref = rng.normal(0.0, 1.0, pos.shape)
        ours = compute_velocities(pos, vel, pref, radii, speeds, None, walls, params)
        theirs = ref.compute_velocities(pos, vel, pref)
        assert ours.dtype == np.float32
        mismatches += int(np.sum(np.any(ours != theirs, axis=-1)))
    return mismatches


def test_bit_identical_in_the_cabin():
    rng = np.random.default_rng(0)
    pos_shift = np.array([0.0, 6.0])
    radii = np.full((300, 9), 1.1)
    speeds = np.ones((300, 9))
    params = OrcaParams()
    ref = PyrvoScenes(300, 9, CABIN, params, radii, speeds)
    for _ in range(4):
        pos = rng.uniform(-4.5, 4.5, (300, 9, 2)) * [1.0, 1.4] + pos_shift
        vel = rng.normal(0.0, 0.6, pos.shape)
        pref = rng.normal(0.0, 0.8, pos.shape)
        ours = compute_velocities(pos, vel, pref, radii, speeds, None, CABIN, params)
        np.testing.assert_array_equal(ours, ref.compute_velocities(pos, vel, pref))


@pytest.mark.parametrize("n_walls", [0, 1, 3, 6])
def test_bit_identical_random_walls_and_parameters(n_walls):
    rng = np.random.default_rng(100 + n_walls)
    for _ in range(3):
        walls = rng.uniform(-5, 5, (n_walls, 2, 2))
        params = OrcaParams(
            time_step=float(rng.uniform(0.1, 0.5)),
            neighbor_dist=float(rng.uniform(1.0, 10.0)),
            max_neighbors=int(rng.integers(0, 12)),
            time_horizon=float(rng.uniform(0.5, 6.0)),
            time_horizon_obst=float(rng.uniform(0.5, 6.0)),
        )
        n_agents = int(rng.integers(1, 15))
        assert _compare(rng, walls, 60, n_agents, params) == 0


def test_walls_split_by_the_obstacle_tree_as_rvo2_splits_them():
    # Two crossing segments: RVO2's tree splits one of them into two edges.
    walls = np.array([[[-3.0, 0.0], [3.0, 0.0]], [[0.0, -3.0], [0.0, 3.0]]])
    assert build_obstacles(walls).point.shape[0] > 4
    assert _compare(np.random.default_rng(7), walls, 100, 6, OrcaParams(), spread=4.0) == 0


def test_absent_agents_take_no_part():
    rng = np.random.default_rng(3)
    pos = rng.uniform(-3, 3, (20, 6, 2))
    vel = rng.normal(0, 0.5, pos.shape)
    pref = rng.normal(0, 0.5, pos.shape)
    mask = np.ones((20, 6), dtype=bool)
    mask[:, 4:] = False
    full = compute_velocities(pos, vel, pref, 0.5, 1.0, mask, CABIN)
    sub = compute_velocities(pos[:, :4], vel[:, :4], pref[:, :4], 0.5, 1.0, None, CABIN)
    np.testing.assert_array_equal(full[:, :4], sub)
    assert np.all(full[:, 4:] == 0)


def test_standing_agents_stay_standing():
    pos = np.array([[[0.0, 3.0], [2.5, 3.0], [-2.5, 6.0]]])
    zeros = np.zeros_like(pos)
    out = compute_velocities(pos, zeros, zeros, 1.1, 1.0, None, CABIN)
    np.testing.assert_array_equal(out, 0.0)


def test_bad_input_is_named():
    pos = np.zeros((2, 3, 2))
    with pytest.raises(ValueError, match="positions"):
        compute_velocities(np.zeros((3, 2)), pos, pos, 1.0, 1.0, None, None)
    with pytest.raises(ValueError, match="pref_velocities"):
        compute_velocities(pos, pos, np.zeros((2, 4, 2)), 1.0, 1.0, None, None)
    with pytest.raises(ValueError, match="mask"):
        compute_velocities(pos, pos, pos, 1.0, 1.0, np.ones((2, 2), bool), None)
    with pytest.raises(ValueError, match="walls"):
        compute_velocities(pos, pos, pos, 1.0, 1.0, None, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="zero length"):
        compute_velocities(pos, pos, pos, 1.0, 1.0, None, np.zeros((1, 2, 2)))
    with pytest.raises(ValueError, match="time horizons"):
        compute_velocities(pos, pos, pos, 1.0, 1.0, None, None, OrcaParams(time_horizon=0.0))
