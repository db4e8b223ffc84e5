"""Typed configs: presets, overrides and named errors."""

from __future__ import annotations

import numpy as np
import pytest

from elevnav.config import ConfigError, from_dict, override, to_dict
from elevnav.world.config import PLACEMENTS, WorldConfig, preset
from elevnav.world.scenarios import load_scenarios, parse_scenario, random_scenario


def test_presets_are_valid_and_placeable():
    for name, n in (("paper", 8), ("metric", 4)):
        cfg = preset(name)
        for placement in PLACEMENTS:
            sc = random_scenario(preset(name, placement=placement), n, np.random.default_rng(0))
            assert sc.humans.shape == (n, 2)
        assert from_dict(WorldConfig, to_dict(cfg)) == cfg


def test_door_placement_puts_half_by_the_door():
    cfg = preset("paper", placement="door")
    sc = random_scenario(cfg, 8, np.random.default_rng(1))
    assert np.all(sc.humans[:4, 1] <= cfg.door_zone)


def test_mixed_placement_draws_each_half_the_time():
    cfg = preset("paper", placement="mixed")
    rng = np.random.default_rng(2)
    by_door = [
        bool(np.all(random_scenario(cfg, 8, rng).humans[:4, 1] <= cfg.door_zone))
        for _ in range(400)
    ]
    # A uniform crowd of 8 almost never has its first four by the door: about half are.
    assert 0.4 < np.mean(by_door) < 0.6
    uniform = preset("paper")
    assert (
        np.mean(
            [
                np.all(random_scenario(uniform, 8, rng).humans[:4, 1] <= cfg.door_zone)
                for _ in range(400)
            ]
        )
        < 0.05
    )


def test_overrides():
    cfg = override(preset("paper"), ["door_width=4", "placement=door", "robot_start=[1, -3]"])
    assert cfg.door_width == 4.0 and cfg.placement == "door" and cfg.robot_start == (1.0, -3.0)


@pytest.mark.parametrize(
    "items, message",
    [
        (["nope=1"], "unknown key 'nope'"),
        (["door_width=wide"], "door_width = 'wide' is not a valid float"),
        (["max_neighbors=2.5"], "max_neighbors = 2.5 is not a valid int"),
        (["robot_visible=1"], "robot_visible = 1 is not a valid bool"),
        (["compliance=2"], "compliance = 2.0 must be in"),
        (["response=shout"], "response = 'shout' must be one of"),
        (["robot_start=[0, 5]"], "robot_start"),
        (["time_limit=9.1"], "whole number of time steps"),
        (["door_width"], "key=value"),
        (["max_neighbors=0"], "max_neighbors = 0 must be >= 1"),
        (["door_width=1.5"], "door_width = 1.5 must be wider than the robot"),
        (["reward_success=nan"], "reward_success = 'nan' is not a valid float"),
        (["time_limit=1e300"], "must be 1 to 100000 time steps"),
        (["time_step=1e10"], "time_limit = 9.0 must be 1 to 100000 time steps"),
    ],
)
def test_bad_overrides_are_named(items, message):
    with pytest.raises(ConfigError, match=message):
        override(preset("paper"), items)


@pytest.mark.parametrize("field", ["reward_success", "reward_timeout", "robot_v_pref"])
def test_non_finite_world_values_are_refused(field):
    for value in (float("nan"), float("-inf")):
        with pytest.raises(ConfigError, match=f"{field} = .* must be finite"):
            WorldConfig(**{field: value})


def test_unknown_preset():
    with pytest.raises(ConfigError, match="unknown preset 'big'"):
        preset("big")


def test_scenario_files(tmp_path):
    cfg = preset("paper")
    path = tmp_path / "cases.json"
    path.write_text('[{"humans": [[0, 3]]}, {"preset": "paper", "humans": [], "robot": [1, -2]}]')
    scs = load_scenarios(path, cfg, "paper")
    assert len(scs) == 2 and scs[1].robot.tolist() == [1.0, -2.0]
    again = parse_scenario(scs[1].to_json(), cfg, "paper")
    assert (
        again.to_json()
        == scs[1].to_json()
        == {"preset": "paper", "humans": [], "robot": [1.0, -2.0]}
    )
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_scenarios(path, cfg)
    with pytest.raises(ValueError, match="cannot read"):
        load_scenarios(tmp_path / "missing.json", cfg)


def test_scenarios_that_must_be_refused(tmp_path):
    cfg = preset("paper")
    path = tmp_path / "cases.json"
    path.write_text("[]")
    with pytest.raises(ValueError, match="holds no scenario"):
        load_scenarios(path, cfg)
    path.write_text('{"preset": "metric", "humans": [[0, 1]], "robot": [0, -0.6]}')
    with pytest.raises(ValueError, match="written for preset 'metric'.*cabin_width = 8.0"):
        load_scenarios(path, cfg)
    assert len(load_scenarios(path, preset("metric"))) == 1
    with pytest.raises(ValueError, match="too close.*safety_space = 0.2"):
        parse_scenario({"humans": [[0, 3], [2.1, 3]]}, cfg)  # a gap of 0.1
    assert len(parse_scenario({"humans": [[0, 3], [2.2, 3]]}, cfg).humans) == 2


def test_train_config_preset_override_builds_that_world():
    from elevnav.train import load_train_config

    cfg = load_train_config("sarl", ["preset=metric"])
    assert cfg.preset == "metric" and cfg.world == preset("metric")
    cfg = load_train_config("sarl", ["preset=metric", "world.door_width=1.0"])
    assert cfg.world == preset("metric", door_width=1.0)
    with pytest.raises(ConfigError, match="batch_size = 100001 must be <= capacity"):
        load_train_config("sarl", ["batch_size=100001"])
    with pytest.raises(ConfigError, match="beep_gate = True needs beep = true"):
        load_train_config("sarl", ["beep_gate=true"])
    assert load_train_config("sarl-beep", ["beep_gate=true"]).beep_gate


# Each shipped model file and the config whose recipe made it.
SHIPPED_RECIPES = {
    "models/sarl.zip": "sarl",
    "models/sarl-beep.zip": "sarl-beep",
    "models/navformer.zip": "navformer",
    "models/navformer-beep.zip": "navformer-beep",
    "models/navformer-beep-need.zip": "navformer-beep-need",
    "models/navformer-beep-searched.zip": "navformer-beep",
    "models/navformer-beep-deep.zip": "navformer-beep",
    "models/metric/navformer-beep-searched.zip": "metric-navformer-beep",
    "models/metric/navformer.zip": "metric-navformer",
    "models/metric/navformer-beep.zip": "metric-navformer-beep",
    "models/exit-navformer-beep.zip": "exit-navformer-beep",
    "models/metric/exit-navformer-beep.zip": "metric-exit-navformer-beep",
    "models/metric/exit-navformer.zip": "metric-exit-navformer",
    "models/exit-navformer.zip": "exit-navformer",
}


@pytest.mark.parametrize("path", sorted(SHIPPED_RECIPES))
def test_every_shipped_model_was_trained_by_its_config(path):
    """`elevnav train NAME` trains with the recorded recipe of the shipped file, its seed
    and world included (only the run's name may differ)."""
    import dataclasses
    from pathlib import Path

    from elevnav.models import load_model
    from elevnav.train.config import TrainConfig, load_train_config
    from elevnav.world.config import saved_world

    _, meta = load_model(Path(__file__).resolve().parents[1] / path)
    stored = dict(meta["train"]["config"])
    world = saved_world(stored.pop("world"), path)
    recorded = dataclasses.replace(from_dict(TrainConfig, stored), world=world)
    config = load_train_config(SHIPPED_RECIPES[path])
    assert {**to_dict(recorded), "name": None} == {**to_dict(config), "name": None}
