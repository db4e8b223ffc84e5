"""Shared fixtures: worlds, scenario helpers, and the headless matplotlib backend."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from elevnav.world.config import preset  # noqa: E402
from elevnav.world.dynamics import World  # noqa: E402
from elevnav.world.scenarios import Scenario  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


@pytest.fixture
def make_state():
    """Build (world, state) for one explicit scene: humans (n, 2), robot (2,)."""

    def make(humans=(), robot=(0.0, -3.0), n_max=8, seed=0, **overrides):
        cfg = preset("paper", **overrides)
        world = World(cfg)
        sc = Scenario(np.array(humans, dtype=float).reshape(-1, 2), np.array(robot, dtype=float))
        return world, world.initial_state([sc], n_max, [np.random.default_rng(seed)])

    return make
