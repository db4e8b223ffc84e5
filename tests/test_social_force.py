"""Social-force people (elevnav.world.social_force): the published model's forces, and a
crowd of them in the world."""

from __future__ import annotations

import numpy as np
import pytest

from elevnav.policies import OrcaPolicy
from elevnav.rollout import run_episodes
from elevnav.world import social_force as sf
from elevnav.world.config import preset, units_per_metre
from elevnav.world.dynamics import World


def _potential(rx, ry, yx, yy, sigma=sf.SIGMA, v0=sf.V0):
    """V0 exp(-b / sigma) with 2 b = sqrt((|r| + |r - y|)^2 - |y|^2) (Helbing and Molnar)."""
    r = np.hypot(rx, ry)
    d = np.hypot(rx - yx, ry - yy)
    b = 0.5 * np.sqrt((r + d) ** 2 - (yx * yx + yy * yy))
    return v0 * np.exp(-b / sigma)


@pytest.mark.parametrize("r, y", [((0.4, 0.1), (0.0, 0.0)), ((0.3, -0.5), (0.6, 0.2))])
def test_the_pair_force_is_minus_the_gradient_of_the_elliptical_potential(r, y):
    out = np.zeros(2)
    sf._pair_force(r[0], r[1], y[0], y[1], sf.SIGMA, sf.V0, out)
    h = 1e-6
    grad = [
        (_potential(r[0] + h, r[1], *y) - _potential(r[0] - h, r[1], *y)) / (2 * h),
        (_potential(r[0], r[1] + h, *y) - _potential(r[0], r[1] - h, *y)) / (2 * h),
    ]
    np.testing.assert_allclose(out, -np.array(grad), rtol=1e-6)


def test_a_walker_is_given_more_room_ahead_than_behind():
    ahead, behind = np.zeros(2), np.zeros(2)
    step = (0.0, 1.0)  # b walks +y, dt_step x v
    sf._pair_force(0.0, 1.5, *step, sf.SIGMA, sf.V0, ahead)  # a 1.5 m ahead of b
    sf._pair_force(0.0, -1.5, *step, sf.SIGMA, sf.V0, behind)
    assert np.linalg.norm(ahead) > np.linalg.norm(behind)


def _scene(pos, pref, vel=None, bounds=(-10.0, 10.0, -10.0, 10.0), dt=0.25):
    pos = np.array(pos, dtype=float)
    n = len(pos)
    out = np.zeros((n, 2), np.float32)
    sf.social_force_scene(
        pos,
        np.zeros((n, 2)) if vel is None else np.array(vel, dtype=float),
        np.array(pref, dtype=float),
        np.full(n, 0.25),
        np.full(n, 0.5),
        np.ones(n, dtype=np.bool_),
        n,
        np.array(bounds),
        dt,
        1.0,
        np.zeros((n, 8)),
        out,
    )
    return out


def test_one_person_relaxes_towards_its_preferred_velocity():
    # No one near and walls 10 m away: each of the 5 substeps moves v by h (v0 - v) / tau.
    v, x, h = 0.0, 0.0, 0.25 / sf.SUBSTEPS
    for _ in range(sf.SUBSTEPS):
        v += h * (0.4 - v) / sf.TAU
        x += h * v
    out = _scene([[0.0, 0.0]], [[0.4, 0.0]])
    assert out[0, 0] == pytest.approx(x / 0.25, rel=1e-6)
    assert abs(out[0, 1]) < 1e-12


def test_standing_people_push_each_other_apart_and_stay_in_the_cabin():
    out = _scene([[0.0, 0.0], [0.6, 0.0]], [[0.0, 0.0], [0.0, 0.0]])
    assert out[0, 0] < 0 < out[1, 0] and out[0, 0] == pytest.approx(-out[1, 0], rel=1e-6)
    wall = _scene([[0.02, 0.0]], [[-1.0, 0.0]], bounds=(0.0, 2.0, -1.0, 1.0))
    assert wall[0, 0] > -0.02 / 0.25 - 1e-6  # the wall force: never past the wall


def test_a_social_force_crowd_spreads_out_and_the_world_stays_finite():
    for name in ("metric", "paper"):
        cfg = preset(name, human_motion="social-force")
        world = World(cfg)
        n = cfg.crowd[1]
        eps = run_episodes(world, OrcaPolicy(), range(20), 0, "test", (n, n), n, 8, record=True)
        spread = np.mean([e.human_displacement for e in eps]) / n
        # People start 0.05 m apart (metric): the repulsion moves each by a large part of a
        # radius (about 0.3 m in metres), then they stand.
        assert 0.1 < spread / units_per_metre(cfg) < 1.0
        lo, hi = world.bounds[0, :2], world.bounds[0, 2:]
        for e in eps:
            pos = np.array(e.positions)[:, 1:]
            assert np.isfinite(pos).all()
            assert (pos[..., 0] >= lo[0]).all() and (pos[..., 0] <= lo[1]).all()
            assert (pos[..., 1] >= hi[0]).all() and (pos[..., 1] <= hi[1]).all()
    orca = run_episodes(World(preset("metric")), OrcaPolicy(), range(20), 0, "test", (4, 4), 4)
    assert all(e.human_displacement == 0.0 for e in orca)  # ORCA people stand still
    with pytest.raises(ValueError, match="human_motion = 'boids' must be one of"):
        preset("paper", human_motion="boids")
