"""Property tests (Hypothesis): config and scenario round trips, the lookahead is the step, and
the order of the humans does not matter."""

from __future__ import annotations

import json

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from elevnav.config import from_dict, override, to_dict
from elevnav.world.config import PLACEMENTS, WorldConfig, preset
from elevnav.world.dynamics import World
from elevnav.world.scenarios import Scenario, parse_scenario, random_scenario

SLOW = settings(max_examples=25, deadline=None)

worlds = st.builds(
    lambda door, radius, placement, response, compliance, delay, visible, kinematics, free: preset(
        "paper",
        door_width=door,
        human_radius=radius,
        placement=placement,
        response=response,
        compliance=compliance,
        reaction_delay=delay,
        robot_visible=visible,
        kinematics=kinematics,
        reward_beep_free=free,
    ),
    door=st.floats(2.5, 8.0),
    radius=st.floats(0.5, 1.0),
    placement=st.sampled_from(PLACEMENTS),
    response=st.sampled_from(["none", "lateral", "radial"]),
    compliance=st.floats(0.0, 1.0),
    delay=st.sampled_from([0.0, 0.25, 0.5]),
    visible=st.booleans(),
    kinematics=st.sampled_from(["holonomic", "unicycle"]),
    free=st.sampled_from([None, -0.5]),
)


@given(worlds)
def test_a_world_config_round_trips(cfg: WorldConfig):
    assert from_dict(WorldConfig, to_dict(cfg)) == cfg
    items = [f"{k}={json.dumps(v)}" for k, v in to_dict(cfg).items()]
    assert override(preset("paper"), items) == cfg


@SLOW
@given(worlds, st.integers(0, 8), st.integers(0, 2**32 - 1))
def test_a_scenario_round_trips(cfg: WorldConfig, n: int, seed: int):
    sc = random_scenario(cfg, n, np.random.default_rng(seed))
    again = parse_scenario(sc.to_json(), cfg)
    np.testing.assert_array_equal(again.humans, sc.humans)
    np.testing.assert_array_equal(again.robot, sc.robot)


def _scene(cfg: WorldConfig, n: int, seed: int, steps: int, order=None):
    """A random scene after `steps` steps of beeping straight in (so the humans move)."""
    world = World(cfg)
    sc = random_scenario(cfg, n, np.random.default_rng(seed))
    humans = sc.humans if order is None else sc.humans[order]
    state = world.initial_state([Scenario(humans, sc.robot)], 8, [np.random.default_rng(seed)])
    state.complies[:] = state.mask  # compliance is drawn per human: make it order-free
    for _ in range(steps):
        state, out = world.step(state, np.array([21]))
        if out.event[0] != 0:
            break
    return world, state


@SLOW
@given(worlds, st.integers(1, 8), st.integers(0, 2**32 - 1), st.integers(0, 6))
def test_the_lookahead_is_the_step(cfg: WorldConfig, n: int, seed: int, steps: int):
    world, state = _scene(cfg, n, seed, steps)
    look = world.lookahead(state, 34)
    for a in range(34):
        nxt, out = world.step(state, np.array([a]))
        obs = world.observe(nxt)
        np.testing.assert_array_equal(look.robot[0, a], obs.robot[0])
        np.testing.assert_array_equal(look.humans[0, a], obs.humans[0])
        assert look.reward[0, a] == out.reward[0] and look.event[0, a] == out.event[0]


@SLOW
@given(worlds, st.integers(2, 8), st.integers(0, 2**32 - 1), st.randoms())
def test_the_order_of_the_humans_does_not_matter(cfg, n, seed, random):
    order = list(range(n))
    random.shuffle(order)
    world_a, a = _scene(cfg, n, seed, 6)
    world_b, b = _scene(cfg, n, seed, 6, order=np.array(order))
    np.testing.assert_array_equal(a.robot_pos, b.robot_pos)
    np.testing.assert_allclose(a.human_pos[0, order], b.human_pos[0, :n], rtol=0, atol=1e-9)
    ra = world_a.lookahead(a, 34)
    rb = world_b.lookahead(b, 34)
    np.testing.assert_array_equal(ra.event, rb.event)
    np.testing.assert_allclose(ra.reward, rb.reward, rtol=0, atol=1e-9)
