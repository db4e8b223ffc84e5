"""Invariants over thousands of random steps: no overlap, nobody leaves, no NaN."""

from __future__ import annotations

import numpy as np
import pytest

from elevnav.world.config import preset
from elevnav.world.dynamics import World
from elevnav.world.scenarios import random_scenario


@pytest.mark.parametrize(
    "overrides", [{}, {"placement": "door", "robot_visible": True}, {"response": "radial"}]
)
def test_random_steps_keep_the_crowd_sane(overrides):
    cfg = preset("paper", **overrides)
    world = World(cfg)
    rng = np.random.default_rng(11)
    n_scenes = 32
    scs = [random_scenario(cfg, int(rng.integers(5, 9)), rng) for _ in range(n_scenes)]
    state = world.initial_state(scs, 8, [np.random.default_rng(i) for i in range(n_scenes)])
    r = cfg.human_radius
    hx = cfg.cabin_width / 2
    for _ in range(100):  # 3200 scene-steps, beeping half the time
        actions = rng.integers(0, 34, n_scenes)
        state, out = world.step(state, actions)
        assert np.all(np.isfinite(out.reward)) and not np.isnan(out.d_t).any()
        for arr in (state.human_pos, state.human_vel, state.robot_pos):
            assert np.all(np.isfinite(arr))
        pos = state.human_pos
        m = state.mask
        inside_x = np.abs(pos[..., 0]) <= hx - r + 1e-9
        inside_y = (pos[..., 1] >= r - 1e-9) & (pos[..., 1] <= cfg.cabin_depth - r + 1e-9)
        assert np.all((inside_x & inside_y) | ~m)
        d = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1)
        both = m[:, :, None] & m[:, None] & ~np.eye(8, dtype=bool)
        assert np.all(d[both] >= 2 * r - 0.05), np.min(d[both])
        # Keep episodes going: restart the robot when it ends or leaves the landing.
        ended = (out.event != 0) | (np.abs(state.robot_pos[:, 0]) > 6)
        state.robot_pos[ended] = cfg.robot_start
        state.step[ended] = 0
