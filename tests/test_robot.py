"""The robot layer: frames, the Navigator deciding from observations, its closed loop against
the in-process policy, its refusals, and deciding from ONNX without PyTorch."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from elevnav.evaluation import run_test_cases
from elevnav.policies import load_policy_or_baseline
from elevnav.policies.crowd_model import observed_state
from elevnav.robot import Command, DoorPose, Navigator
from elevnav.robot.navigator import outside_robot, prediction_error
from elevnav.robot.sim import NavigatorPolicy, robot_inputs
from elevnav.world.config import preset
from elevnav.world.dynamics import World

MODELS = Path(__file__).resolve().parents[1] / "models"
METRIC = MODELS / "metric" / "navformer-beep.zip"
PAPER = MODELS / "navformer-beep.zip"
EXIT = MODELS / "exit-navformer-beep.zip"
DOOR = (1.3, -2.1, 0.7)  # a door somewhere in the building's map, facing 40 degrees


def test_the_door_pose_maps_cabin_axes_into_the_map():
    door = DoorPose(2.0, 3.0, 0.0)  # the cabin lies along map +x
    np.testing.assert_allclose(door.points_to_map(np.array([0.0, 1.0])), [3.0, 3.0])
    np.testing.assert_allclose(door.points_to_map(np.array([1.0, 0.0])), [2.0, 2.0])  # right
    assert door.yaw_to_cabin(0.0) == pytest.approx(math.pi / 2)  # facing in
    rng = np.random.default_rng(0)
    p = rng.normal(size=(5, 2))
    for pose in (DoorPose(*DOOR), DoorPose(0.0, 0.0, math.pi / 2)):
        np.testing.assert_allclose(pose.points_to_cabin(pose.points_to_map(p)), p, atol=1e-12)
        np.testing.assert_allclose(pose.vectors_to_map(pose.vectors_to_cabin(p)), p, atol=1e-12)
    identity = DoorPose(0.0, 0.0, math.pi / 2)
    np.testing.assert_array_equal(identity.points_to_cabin(p), p)  # bit for bit
    with pytest.raises(ValueError, match="door must be finite"):
        DoorPose.of((0.0, float("nan"), 1.0))


def test_the_observed_crowd_keeps_what_a_robot_sees_and_nothing_hidden(make_state):
    world, state = make_state([[0.0, 2.0], [2.5, 5.0]])
    state.human_vel[0, 0] = (0.5, -0.25)
    state.human_goal[0, 0] = (-3.0, 2.0)
    state.react_at[0, 1] = 4.0
    seen = observed_state(state, "observed", 0.25)
    np.testing.assert_array_equal(seen.human_goal[0, 0], [0.125, 1.9375])
    np.testing.assert_array_equal(seen.human_goal[0, 1], [2.5, 5.0])
    assert np.isinf(seen.react_at).all() and not seen.pending.any() and seen.complies.all()
    for kept in ("robot_pos", "robot_vel", "human_pos", "human_vel", "mask", "step"):
        np.testing.assert_array_equal(getattr(seen, kept), getattr(state, kept))
    np.testing.assert_array_equal(
        observed_state(state, "standing", 0.25).human_goal, state.human_pos
    )
    assert observed_state(state, "exact", 0.25) is state


# An exit's robot drives from (0, 3) to the goal line y = -1 in 16 steps of exactly 0.25 in
# the simulator; through a turned door it arrives a rounding error short of it, one step later
# (test case 46 below): the exit is checked at the identity door, which is exact.
IDENTITY = (0.0, 0.0, math.pi / 2)


@pytest.mark.parametrize(
    ("model", "humans", "cases", "changes", "door"),
    [
        (METRIC, 4, 200, {}, DOOR),
        (PAPER, 8, 100, {}, DOOR),
        (EXIT, 10, 50, {"landing_humans": 2, "crowd": (7, 10)}, IDENTITY),  # 2 waiting outside
    ],
)
def test_the_closed_loop_through_the_navigator_equals_the_in_process_policy(
    model, humans, cases, changes, door
):
    policy, cfg, _ = load_policy_or_baseline(str(model))
    cfg = dataclasses.replace(cfg, **changes)
    policy.predict("observed", World(cfg))
    batched = run_test_cases(policy, cfg, humans, cases, seed=0, num_envs=32)
    one_by_one = run_test_cases(
        NavigatorPolicy(Navigator.load(model, door=door)), cfg, humans, cases, seed=0, num_envs=1
    )
    assert [(e.event, e.steps, e.beeps) for e in one_by_one] == [
        (e.event, e.steps, e.beeps) for e in batched
    ]
    assert {e.event for e in batched} >= {"success"}


def test_a_command_is_the_move_in_the_base_and_the_map_frame():
    nav = Navigator.load(METRIC, door=DOOR)
    world = World(nav.cfg)
    policy, cfg, _ = load_policy_or_baseline(str(METRIC))
    from elevnav.rollout import episode_rng, episode_scenario

    scenario = episode_scenario(0, "test", 4_000_000, cfg, 4)
    state = world.initial_state([scenario], 4, [episode_rng(0, "test", 4_000_000)])
    inputs = robot_inputs(state, 0, nav.door, cfg.time_step)
    cmd = nav.decide(**inputs)
    assert isinstance(cmd, Command) and cmd.status == "entering" and cmd.ignored == 0
    speed, turn = world.moves[cmd.action % 17]
    assert (cmd.linear, cmd.angular, cmd.vx, cmd.vy) == (speed, turn, speed, 0.0)
    v_cabin, _ = world.motion(state.robot_heading, np.array([cmd.action]))
    np.testing.assert_allclose([cmd.map_vx, cmd.map_vy], nav.door.vectors_to_map(v_cabin[0]))
    assert cmd.beep == (cmd.action >= 17) and math.isfinite(cmd.value)


def test_the_navigator_takes_any_number_of_people_and_stops_inside_or_late():
    nav = Navigator.load(METRIC)
    for k, n in enumerate((0, 1, 3, 6, 0)):
        people = np.column_stack(
            [np.linspace(-0.5, 0.5, n), np.full(n, 1.0), np.zeros((n, 2)), np.full(n, 0.25)]
        )
        cmd = nav.decide((0.0, -0.6, math.pi / 2), (0.0, 0.0), people, stamp=0.25 * k)
        assert cmd.status == "entering" and cmd.action >= 0
    outside = np.array([[0.0, -1.0, 0.0, 0.0, 0.25], [0.0, 1.0, 0.0, 0.0, 0.25]])
    assert nav.decide((0.5, -0.6, math.pi / 2), (0.0, 0.0), outside, 1.5).ignored == 1
    late = nav.decide((0.0, -0.6, math.pi / 2), (0.0, 0.0), [], stamp=nav.cfg.time_limit)
    assert (late.status, late.linear, late.angular, late.action) == ("gave_up", 0.0, 0.0, -1)
    nav.reset()
    inside = nav.decide((0.0, 0.5, math.pi / 2), (0.0, 0.0), [], stamp=100.0)
    assert (inside.status, inside.linear, inside.beep) == ("inside", 0.0, False)


def test_a_person_seen_inside_the_robot_is_moved_out_to_touch_it():
    robot, rr = np.array([1.0, 2.0]), 0.3
    xy = np.array([[1.2, 2.0], [1.0, 2.0], [2.0, 2.0], [1.0, 1.55]])
    radius = np.array([0.25, 0.25, 0.25, 0.1])
    out = outside_robot(xy, radius, robot, rr)
    np.testing.assert_allclose(out[0], [1.55, 2.0])  # straight away from the robot's centre
    np.testing.assert_allclose(out[1], [1.55, 2.0])  # at its very centre: ahead in +x
    np.testing.assert_array_equal(out[2:], xy[2:])  # clear of it: as seen
    assert np.all(np.hypot(*(out - robot).T) >= rr + radius)
    # The Navigator plans from the people moved out: the scene it builds has no overlap.
    nav = Navigator.load(METRIC)
    people = [[0.1, 0.1, 0.0, 0.0, 0.25], [0.0, 1.0, 0.0, 0.0, 0.25]]
    state, _ = nav.scene(np.array([0.0, 0.1, math.pi / 2]), np.zeros(2), np.array(people), 0)
    gap = np.hypot(*(state.human_pos[0] - state.robot_pos[0]).T) - 0.25 - nav.cfg.robot_radius
    assert 0 <= gap[0] < 1e-6 and gap[1] == pytest.approx(0.45)
    assert nav.decide((0.0, 0.1, math.pi / 2), (0.0, 0.0), people, 0.0).action >= 0


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (dict(pose=(0.0, float("nan"), 0.0)), "pose must be finite"),
        (dict(pose=(0.0, 0.0)), "pose must be 3 numbers"),
        (dict(velocity=(0.0, float("inf"))), "velocity must be finite"),
        (dict(people=np.zeros((2, 4))), r"people must be \(N, 5\)"),
        (dict(people=[[0.0, 1.0, 0.0, float("nan"), 0.25]]), "people row 0 is not finite"),
        (dict(people=[[0.0, 1.0, 0.0, 0.0, -0.25]]), "radius -0.25"),
        (dict(stamp=float("nan")), "stamp must be a finite"),
        (dict(stamp=-1.0), "out of order"),
    ],
)
def test_bad_inputs_are_refused_naming_them(call, message):
    nav = Navigator.load(METRIC)
    nav.decide((0.0, -0.6, math.pi / 2), (0.0, 0.0), [], stamp=0.0)
    args = dict(pose=(0.0, -0.6, math.pi / 2), velocity=(0.0, 0.0), people=[], stamp=0.25) | call
    with pytest.raises(ValueError, match=message):
        nav.decide(**args)


def test_the_navigator_refuses_what_it_cannot_run():
    with pytest.raises(ValueError, match="model file"):
        Navigator.load("orca")
    with pytest.raises(ValueError, match="crowd_model must be"):
        Navigator.load(METRIC, crowd_model="exact")
    with pytest.raises(ValueError, match="shield_margin"):
        Navigator.load(METRIC, shield_margin=-0.1)
    with pytest.raises(ValueError, match="shield_hold must be True or False, got 'yes'"):
        Navigator.load(METRIC, shield_hold="yes")  # type: ignore[arg-type]
    assert Navigator.load(METRIC, cabin=(2.0, 2.5), door_width=1.0).cfg.cabin_width == 2.0


def test_an_onnx_navigator_decides_without_pytorch(tmp_path):
    pytest.importorskip("onnxruntime")
    from elevnav.deploy.onnx_model import export_onnx

    export_onnx(METRIC, tmp_path / "m.onnx")
    script = f"""
import sys
sys.modules["torch"] = None  # any import of PyTorch now fails
import numpy as np
from elevnav.robot import Navigator
nav = Navigator.load({str(tmp_path / "m.onnx")!r}, door={DOOR!r})
people = np.array([[1.3, -1.2, 0.0, 0.0, 0.25]])
cmd = nav.decide(({DOOR[0]} - 0.3, {DOOR[1]} - 0.4, 0.7 + 1.5708), (0.0, 0.0), people, 0.0)
assert cmd.action >= 0, cmd
print(cmd.action)
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    zip_nav = Navigator.load(METRIC, door=DOOR)
    people = np.array([[1.3, -1.2, 0.0, 0.0, 0.25]])
    cmd = zip_nav.decide((DOOR[0] - 0.3, DOOR[1] - 0.4, 0.7 + 1.5708), (0.0, 0.0), people, 0.0)
    assert int(out.stdout.split()[-1]) == cmd.action


def test_an_arc_step_ends_where_a_differential_drive_does():
    cfg = preset("metric", unicycle_step="arc")
    world = World(cfg)
    v, w = world.moves[0]  # full speed, full right turn
    velocity, heading = world.motion(np.array([0.3]), np.array([0]))
    dt = cfg.time_step
    end = np.array(
        [
            v / w * (math.sin(0.3 + w * dt) - math.sin(0.3)),
            -v / w * (math.cos(0.3 + w * dt) - math.cos(0.3)),
        ]
    )
    np.testing.assert_allclose(velocity[0] * dt, end, rtol=1e-12)
    assert heading[0] == pytest.approx(0.3 + w * dt)
    straight, _ = world.motion(np.array([0.3]), np.array([3]))
    np.testing.assert_allclose(straight[0], v * np.array([math.cos(0.3), math.sin(0.3)]))


def test_the_shield_margin_keeps_the_predicted_gap_where_any_action_does(make_state):
    from test_policies import _PreferLeftOfDoor

    from elevnav.policies import ValuePolicy

    world, state = make_state([[-1.1, 0.9]], robot=(0.0, -1.2))
    look = world.lookahead(state, 34)
    margin = 0.3
    assert (look.gap[0] >= margin).any() and ((look.gap[0] >= 0) & (look.gap[0] < margin)).any()
    plain = ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount)
    kept = ValuePolicy(_PreferLeftOfDoor(), 34, world.cfg.discount, shield_margin=margin)
    assert (plain.allowed(look)[0] == (look.gap[0] >= 0)).all()
    assert (kept.allowed(look)[0] == (look.gap[0] >= margin)).all()
    assert look.gap[0, kept.act(world, state).action[0]] >= margin


def test_a_held_margin_keeps_the_widest_gap_where_no_action_keeps_the_margin():
    from test_policies import _PreferLeftOfDoor

    from elevnav.policies import ValuePolicy

    gap = np.array([[0.2, 0.05, -0.1], [0.03, 0.02, -0.5], [-0.3, -0.1, -0.2]])
    soft = ValuePolicy(_PreferLeftOfDoor(), 3, 0.9, shield_margin=0.1)
    held = ValuePolicy(_PreferLeftOfDoor(), 3, 0.9, shield_margin=0.1, shield_hold=True)
    assert soft._allowed(gap).tolist() == [[1, 0, 0], [1, 1, 0], [1, 1, 1]]
    assert held._allowed(gap).tolist() == [[1, 0, 0], [1, 0, 0], [0, 1, 0]]
    # the beep gate comes second: it narrows the held choice, or leaves it where it shuts
    # every one out
    gap = np.array([[0.2, 0.15, 0.0], [0.2, -0.1, -0.2]])
    gate = np.array([[0, 1, 1], [0, 1, 1]], bool)
    assert held._allowed(gap, gate).tolist() == [[0, 1, 0], [1, 0, 0]]


def test_evaluate_records_what_the_lookahead_knew(tmp_path):
    import json

    from elevnav.cli import main

    out = tmp_path / "r.json"
    args = ["evaluate", str(METRIC), "--humans", "2", "--episodes", "3", "--quiet"]
    assert (
        main(
            [*args, "--lookahead-model", "observed", "--shield-margin", "0.01", "--json", str(out)]
        )
        == 0
    )
    decision = json.loads(out.read_text())["decision"]
    assert (decision["lookahead_model"], decision["shield_margin"]) == ("observed", 0.01)
    assert decision["shield_hold"] is False
    assert main([*args, "--shield-margin", "0.05", "--shield-hold", "--json", str(out)]) == 0
    decision = json.loads(out.read_text())["decision"]
    assert (decision["shield_margin"], decision["shield_hold"]) == (0.05, True)
    assert Navigator.load(METRIC, shield_hold=True).policy.shield_hold is True
    assert main(["evaluate", "orca", "--episodes", "2", "--lookahead-model", "observed"]) == 2


def test_the_frames_figure_is_drawn(tmp_path):
    from elevnav.viz.robot_frames import draw_robot_frames

    out = draw_robot_frames(tmp_path / "frames.png")
    assert out.stat().st_size > 10_000


def test_a_robot_that_cannot_know_who_heeds_a_beep_doubts_it():
    from elevnav.policies.value import doubt_beeps

    gap = np.arange(34, dtype=float)[None].repeat(2, 0)
    gap[1, 3] = -1.0  # move 3 collides unless people heed the beep
    doubted = doubt_beeps(gap)
    np.testing.assert_array_equal(doubted[:, :17], gap[:, :17])
    np.testing.assert_array_equal(doubted[0, 17:], np.arange(17))
    assert doubted[1, 17 + 3] == -1.0


def test_noisy_senses_see_every_person_off_by_their_noise_and_velocities_by_differences():
    from elevnav.robot.senses import NoisySenses
    from elevnav.world.scenarios import Scenario

    cfg = preset("paper")
    world = World(cfg)
    sc = Scenario(np.array([[0.0, 3.0], [2.0, 6.0]]), np.array([0.0, -3.0]))
    state = world.initial_state([sc], 8, [np.random.default_rng(0)])
    door = DoorPose(*DOOR)
    truth = robot_inputs(state, 0, door, cfg.time_step)["people"]
    senses = NoisySenses(cfg, door)
    senses.reset(None)
    np.testing.assert_array_equal(senses.people(state, 0, 0.0), truth)  # no generator: no noise
    runs = []
    for _ in range(2):
        senses.reset(np.random.default_rng(5))
        runs.append(np.stack([senses.people(state, 0, 0.25 * k) for k in range(400)]))
    np.testing.assert_array_equal(runs[0], runs[1])  # the same generator, the same noise
    seen = runs[0]
    assert seen.shape == (400, 2, 5)
    error = seen[:, :, :2] - truth[:, :2]
    assert np.std(error) == pytest.approx(0.05 * 4, rel=0.05)  # 0.05 m in the paper's units
    np.testing.assert_allclose(seen[1:, :, 2:4], np.diff(seen[:, :, :2], axis=0) / 0.25)
    assert (seen[:, :, 4] == truth[:, 4]).all()
    with pytest.raises(ValueError, match="sigma must be finite"):
        NoisySenses(cfg, door, sigma=-1.0)


def test_evaluate_with_noisy_senses_records_them(tmp_path):
    from elevnav.cli import main

    out = tmp_path / "r.json"
    args = ["evaluate", str(METRIC), "--sense", "noisy", "--humans", "2", "--episodes", "3"]
    assert main([*args, "--json", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert data["decision"]["sense"] == "noisy"
    assert data["decision"]["lookahead_model"] == "observed"
    assert main(["evaluate", "orca", "--sense", "noisy", "--episodes", "2", "--quiet"]) == 2


def test_a_model_file_decides_by_its_own_rule_unless_told_otherwise(tmp_path):
    from elevnav.deploy.onnx_model import export_onnx
    from elevnav.evaluation import decision_rule, evaluate
    from elevnav.models import ModelFileError, load_policy, set_decision

    own = tmp_path / "own.zip"
    set_decision(METRIC, own, {"lookahead_model": "observed", "shield_margin": 0.01})
    policy, world = load_policy(own)
    assert (policy.crowd_model, policy.shield_margin) == ("observed", 0.01)
    assert policy.model_world is not None and policy.model_world.cfg == world
    base, _ = load_policy(METRIC)
    assert (base.crowd_model, base.shield_margin) == ("exact", 0.0)  # no rule: the paper's
    assert decision_rule(policy, True)["lookahead_model"] == "observed"
    # evaluate takes the file's rule, as if told it; told otherwise, it obeys.
    told = evaluate(
        str(METRIC),
        world,
        [3],
        20,
        0,
        progress=False,
        lookahead_model="observed",
        shield_margin=0.01,
    )
    assert evaluate(str(own), world, [3], 20, 0, progress=False) == told
    exact = evaluate(str(METRIC), world, [3], 20, 0, progress=False)
    assert (
        evaluate(
            str(own), world, [3], 20, 0, progress=False, lookahead_model="exact", shield_margin=0.0
        )
        == exact
    )
    nav = Navigator.load(own)
    assert (nav.policy.crowd_model, nav.policy.shield_margin) == ("observed", 0.01)
    assert Navigator.load(own, shield_margin=0.0).policy.shield_margin == 0.0
    onnx = tmp_path / "own.onnx"
    export_onnx(own, onnx)
    nav = Navigator.load(onnx)
    assert (nav.policy.crowd_model, nav.policy.shield_margin) == ("observed", 0.01)
    deep = tmp_path / "deep.zip"
    set_decision(METRIC, deep, {"lookahead_model": "observed", "lookahead": 2, "beam": 4})
    searched = evaluate(str(deep), world, [3], 10, 0, progress=False)
    assert searched == evaluate(
        str(METRIC), world, [3], 10, 0, progress=False, search=(2, 4), lookahead_model="observed"
    )
    policy, _ = load_policy(deep)
    assert decision_rule(policy, True) | {"beep_gate": None} == {
        "shield": True,
        "lookahead": 2,
        "beam": 4,
        "beep_gate": None,
        "lookahead_model": "observed",
        "shield_margin": 0.0,
        "shield_hold": False,
    }
    assert (Navigator.load(deep).policy.depth, Navigator.load(deep, lookahead=1).policy.depth) == (
        2,
        1,
    )
    for rule, message in (
        ({"lookahead_model": "psychic"}, "lookahead_model = 'psychic'"),
        ({"shield_margin": "0.1"}, "shield_margin = '0.1'"),
        ({"shield_margin": float("nan")}, "shield_margin = nan"),
        ({"shield_hold": 1}, "shield_hold = 1 is not true or false"),
        ({"depth": 2}, "unknown key 'depth'"),
        ({"lookahead": 0}, "lookahead = 0 is not an integer 1..64"),
        ({"lookahead": 2.0}, "lookahead = 2.0 is not"),
        ({"beam": 0}, r"beam = 0 is not an integer 1..64 or null"),
    ):
        with pytest.raises(ModelFileError, match=message):
            set_decision(METRIC, tmp_path / "bad.zip", rule)


def test_a_model_files_rule_changes_the_world_its_lookahead_predicts(tmp_path):
    """`model_set` in a file's rule (E31's collision price) is the evaluation's `--model-set`:
    the same episodes, recorded in the result, carried by the Navigator and the ONNX export,
    and composed with an evaluation's own."""
    from elevnav.deploy.onnx_model import export_onnx
    from elevnav.evaluation import decision_rule, evaluate
    from elevnav.evaluation.rule import Rule, apply_rule
    from elevnav.models import ModelFileError, load_policy, set_decision

    price = ["reward_collision=-2.5"]
    priced = tmp_path / "priced.zip"
    set_decision(METRIC, priced, {"lookahead_model": "observed", "model_set": price})
    policy, world = load_policy(priced)
    assert policy.model_set == tuple(price) and world.reward_collision == -0.25
    assert policy.model_world is not None and policy.model_world.cfg.reward_collision == -2.5
    assert decision_rule(policy, True)["model_set"] == price
    assert "model_set" not in decision_rule(policy, True, lookahead_model="exact")
    told = evaluate(
        str(METRIC), world, [3], 20, 0, progress=False, lookahead_model="observed", model_set=price
    )
    assert evaluate(str(priced), world, [3], 20, 0, progress=False) == told
    out = tmp_path / "told.json"  # the CLI records the evaluation's change once
    cli = [sys.executable, "-m", "elevnav", "evaluate", str(METRIC), "--humans", "3"]
    cli += ["--episodes", "2", "--lookahead-model", "observed", "--model-set", *price]
    proc = subprocess.run([*cli, "--quiet", "--json", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads(out.read_text())["decision"]["model_set"] == price
    policy, _ = load_policy(priced)
    apply_rule(policy, Rule(model_set=("reward_timeout=-3",)), world)
    assert policy.model_set == (*price, "reward_timeout=-3")
    assert (policy.model_world.cfg.reward_collision, policy.model_world.cfg.reward_timeout) == (
        -2.5,
        -3,
    )
    onnx = tmp_path / "priced.onnx"
    export_onnx(priced, onnx)
    for path in (priced, onnx):
        nav = Navigator.load(path, crowds=(("robot_visible=true",),))
        assert nav.world.cfg.reward_collision == -0.25  # it acts in the file's world
        assert [w.cfg.reward_collision for w in nav.crowds] == [-2.5, -2.5]
    for rule, message in (
        ({"lookahead_model": "observed", "model_set": "reward_collision=-2.5"}, "not a list"),
        ({"lookahead_model": "observed", "model_set": ["reward_collision"]}, "not a list"),
        ({"model_set": price}, "lookahead_model is exact"),
        ({"lookahead_model": "observed", "model_set": ["speed_of_light=1"]}, "speed_of_light"),
    ):
        with pytest.raises(ModelFileError, match=message):
            set_decision(METRIC, tmp_path / "bad.zip", rule)


def test_a_prediction_is_scored_by_each_seen_person_nearest_predicted_place():
    predicted = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert prediction_error(predicted, np.array([[0.0, 0.5]])) == 0.5
    assert prediction_error(predicted, np.array([[1.0, 1.0], [0.0, 0.0]])) == 0.5
    assert prediction_error(predicted, np.zeros((0, 2))) == 0.0
    assert prediction_error(np.zeros((0, 2)), predicted) == 0.0


@pytest.mark.parametrize(
    "sets, chosen",
    [((), {0}), (("human_motion=social-force", "robot_visible=true"), {1})],
)
def test_the_navigator_predicts_with_the_crowd_model_that_predicted_best(sets, chosen):
    # The metric model among restless social-force people who see it, or the crowd it was
    # trained in; its candidate crowd model: those social-force people. Each decision's
    # choice follows the errors it has summed so far, and once people have moved the right
    # model has the smaller sum.
    from elevnav.config import override
    from elevnav.rollout import episode_rng, episode_scenario

    social = ("human_motion=social-force", "robot_visible=true")
    nav = Navigator.load(METRIC, crowds=(social,))
    assert len(nav.crowds) == 2 and nav.crowds[1].cfg.human_motion == "social-force"
    cfg = override(nav.cfg, list(sets))
    world = World(cfg)
    scenario = episode_scenario(0, "test", 4_000_000, cfg, 4)
    state = world.initial_state([scenario], 4, [episode_rng(0, "test", 4_000_000)])
    used = []
    for _ in range(12):
        cmd = nav.decide(**robot_inputs(state, 0, nav.door, cfg.time_step))
        if cmd.action < 0:
            break
        assert cmd.crowd == int(np.argmin(nav.errors))
        used.append(cmd.crowd)
        state, out = world.step(state, np.array([cmd.action]))
        if out.event[0] != 0:
            break
    assert used[0] == 0 and set(used[4:]) == chosen
    alone = Navigator.load(METRIC)
    assert len(alone.crowds) == 1


def test_evaluate_with_a_candidate_crowd_records_it(tmp_path):
    from elevnav.cli import main

    out = tmp_path / "r.json"
    social = "human_motion=social-force,robot_visible=true"
    args = ["evaluate", str(METRIC), "--humans", "2", "--episodes", "3", "--quiet"]
    assert main([*args, "--candidate-crowd", social, "--json", str(out)]) == 0
    decision = json.loads(out.read_text())["decision"]
    assert decision["candidate_crowds"] == [social]
    assert decision["lookahead_model"] == "observed"
    assert main([*args, "--candidate-crowd", social, "--workers", "2"]) == 2
    assert main(["evaluate", "orca", "--episodes", "2", "--candidate-crowd", social]) == 2
    assert main([*args, "--candidate-crowd", "human_motion=bogus"]) == 2
