"""ONNX export: onnxruntime gives PyTorch's values, and the ONNX policy PyTorch's decisions."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from elevnav.cli import main
from elevnav.deploy.onnx_model import (
    TOLERANCE,
    OnnxValue,
    export_onnx,
    load_onnx_policy,
    mismatch,
    onnx_metadata,
)
from elevnav.evaluation import run_test_cases
from elevnav.models import ModelFileError, load_model, load_policy, save_model
from elevnav.nets import make_network
from elevnav.world.config import preset
from elevnav.world.dynamics import World
from elevnav.world.scenarios import random_scenario

pytest.importorskip("onnxruntime")  # the optional extra; CI installs it

MODELS = Path(__file__).resolve().parents[1] / "models"


def _unicycle_model(path: Path) -> Path:
    torch.manual_seed(0)
    net = make_network("navformer", robot_in=9)
    save_model(path, net, "navformer", {"robot_in": 9}, 34, preset("paper", kinematics="unicycle"))
    return path


def _values(session, robot, humans, mask):
    return session.run(None, {"robot": robot, "humans": humans, "mask": mask.astype(np.int8)})


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("onnx")
    files = {}
    for name in ("sarl", "navformer-beep"):
        export_onnx(MODELS / f"{name}.zip", out / f"{name}.onnx")
        files[name] = (MODELS / f"{name}.zip", out / f"{name}.onnx")
    zip_path = _unicycle_model(out / "unicycle.zip")
    export_onnx(zip_path, out / "unicycle.onnx")
    files["unicycle"] = (zip_path, out / "unicycle.onnx")
    return files


@pytest.mark.parametrize("name", ["sarl", "navformer-beep", "unicycle"])
def test_onnxruntime_equals_pytorch_on_random_states(exported, name):
    model, onnx_file = exported[name]
    net, _ = load_model(model)
    session = OnnxValue(onnx_file).session
    rng = np.random.default_rng(1)
    for b, n in [(1, 1), (7, 5), (300, 8), (16, 12)]:  # the batch and the crowd are dynamic
        robot = rng.normal(size=(b, net.robot_in))
        humans = rng.normal(size=(b, n, 7))
        mask = (rng.random((b, n)) < 0.75).astype(np.int8)
        robot, humans = robot.astype(np.float32), humans.astype(np.float32)
        got = _values(session, robot, humans, mask)
        with torch.no_grad():
            want = net(*(torch.from_numpy(a) for a in (robot, humans, mask)))
        assert got[0].shape == (b, 1) and got[1].shape == (b, n)
        assert np.abs(got[0] - want[0].numpy()).max() <= 1e-5
        assert np.abs(got[1] - want[1].numpy()).max() <= 1e-5
        # Three times wider: values up to ~50, equal to 1e-5 of their size.
        wide = (robot * 3, humans * 3, mask)
        got = _values(session, *wide)
        with torch.no_grad():
            want = net(*(torch.from_numpy(a) for a in wide))
        assert mismatch(got[0], want[0].numpy()) <= TOLERANCE


@pytest.mark.parametrize("name", ["sarl", "navformer-beep", "unicycle"])
def test_onnxruntime_equals_pytorch_on_real_states(exported, name):
    model, onnx_file = exported[name]
    net, meta = load_model(model)
    policy, cfg = load_onnx_policy(onnx_file)
    session = OnnxValue(onnx_file).session
    world = World(cfg)
    rng = np.random.default_rng(2)
    scs = [random_scenario(cfg, int(rng.integers(5, 9)), rng) for _ in range(16)]
    state = world.initial_state(scs, 8, [np.random.default_rng(i) for i in range(16)])
    for _ in range(4):
        look = world.lookahead(state, meta["n_actions"])
        robot = look.robot.reshape(-1, look.robot.shape[-1])
        humans = look.humans.reshape(-1, 8, 7)
        mask = look.mask.reshape(-1, 8)
        got = _values(session, robot, humans, mask)
        with torch.no_grad():
            want = net(torch.from_numpy(robot), torch.from_numpy(humans), torch.from_numpy(mask))
        assert np.abs(got[0] - want[0].numpy()).max() <= 1e-5
        state, _ = world.step(state, policy.act(world, state).action)


def test_the_metadata_says_how_to_use_it(exported):
    info = onnx_metadata(exported["unicycle"][1])
    assert info["kinematics"] == "unicycle" and info["n_actions"] == 34
    assert info["move_columns"] == ["speed", "turn_rate"]
    assert np.array_equal(info["moves"], World(preset("paper", kinematics="unicycle")).moves)
    assert info["robot_features"][-2:] == ["cos_heading", "sin_heading"]
    assert info["world"] == json.loads(json.dumps(load_model(exported["unicycle"][0])[1]["world"]))
    assert onnx_metadata(exported["sarl"][1])["move_columns"] == ["v_x", "v_y"]


def test_a_model_trained_with_the_gate_acts_with_it_from_onnx(tmp_path):
    net, world = make_network("sarl"), preset("paper")
    for gate in (False, True):
        save_model(
            tmp_path / "m.zip",
            net,
            "sarl",
            {},
            34,
            world,
            {"train": {"config": {"beep_gate": gate}}},
        )
        assert export_onnx(tmp_path / "m.zip", tmp_path / "m.onnx")["beep_gate"] is gate
        assert load_onnx_policy(tmp_path / "m.onnx")[0].beep_gate is gate


def test_the_onnx_policy_takes_the_same_decisions(exported):
    model, onnx_file = exported["navformer-beep"]
    decisions = {}
    for kind, (policy, cfg) in {
        "torch": load_policy(model),
        "onnx": load_onnx_policy(onnx_file),
    }.items():
        taken: list[np.ndarray] = []
        act = policy.act

        def logged(world, state, rngs=None, act=act, taken=taken):
            decision = act(world, state, rngs)
            taken.append(decision.action.copy())
            return decision

        policy.act = logged
        episodes = run_test_cases(policy, cfg, 8, 200, seed=0)
        decisions[kind] = (np.concatenate(taken), [(e.event, e.steps) for e in episodes])
    assert len(decisions["torch"][1]) == 200
    np.testing.assert_array_equal(decisions["onnx"][0], decisions["torch"][0])
    assert decisions["onnx"][1] == decisions["torch"][1]


def test_the_cli_exports_and_evaluates_an_onnx_file(tmp_path, capsys):
    out = tmp_path / "nb.onnx"
    assert main(["export", str(MODELS / "navformer-beep.zip"), "--onnx", str(out)]) == 0
    assert "34 actions, holonomic robot" in capsys.readouterr().out
    for source in (MODELS / "navformer-beep.zip", out):
        args = ["evaluate", str(source), "--humans", "6", "--episodes", "30", "--quiet"]
        assert main([*args, "--json", str(tmp_path / f"{source.suffix[1:]}.json")]) == 0
    a = json.loads((tmp_path / "zip.json").read_text())["results"]
    b = json.loads((tmp_path / "onnx.json").read_text())["results"]
    assert a == b


def test_files_that_are_not_elevnav_onnx_are_refused(tmp_path, capsys):
    with pytest.raises(ModelFileError, match="does not exist"):
        onnx_metadata(tmp_path / "missing.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x00not a protobuf\xff" * 10)
    with pytest.raises(ModelFileError, match="not an ONNX file"):
        onnx_metadata(junk)
    plain = tmp_path / "plain.onnx"
    with warnings.catch_warnings():  # the TorchScript exporter's deprecation notice
        warnings.simplefilter("ignore")
        torch.onnx.export(torch.nn.Linear(3, 1), (torch.zeros(1, 3),), str(plain), dynamo=False)
    with pytest.raises(ModelFileError, match="not one elevnav exported"):
        onnx_metadata(plain)
    assert main(["evaluate", str(plain), "--episodes", "1", "--quiet"]) == 2
    assert "not one elevnav exported" in capsys.readouterr().err
    assert main(["export", str(junk), "--onnx", str(tmp_path / "x.onnx")]) == 2
    assert not (tmp_path / "x.onnx").exists()


def test_a_damaged_or_edited_export_is_refused(exported, tmp_path):
    """One changed weight, or edited metadata, and the file no longer loads."""
    import onnx
    from onnx import numpy_helper

    from elevnav.deploy.onnx_model import load_onnx_policy

    source = exported["sarl"][1]
    proto = onnx.load(str(source))
    init = proto.graph.initializer[0]
    w = numpy_helper.to_array(init).copy()
    w.flat[0] += 1.0
    init.CopyFrom(numpy_helper.from_array(w, init.name))
    edited = tmp_path / "edited.onnx"
    onnx.save(proto, str(edited))
    with pytest.raises(ModelFileError, match="damaged"):
        load_onnx_policy(edited)
    proto = onnx.load(str(source))
    entry = next(p for p in proto.metadata_props if p.key == "elevnav")
    info = json.loads(entry.value)
    for key, value, message in (
        ("n_actions", 18, "not 17 or 34"),
        ("beep_gate", "no", "must be a bool"),
        ("version", 1, "export the model again"),
    ):
        entry.value = json.dumps(info | {key: value})
        bad = tmp_path / f"{key}.onnx"
        onnx.save(proto, str(bad))
        with pytest.raises(ModelFileError, match=message):
            load_onnx_policy(bad)
    entry.value = "{not json"
    onnx.save(proto, str(tmp_path / "json.onnx"))
    with pytest.raises(ModelFileError, match="not JSON"):
        load_onnx_policy(tmp_path / "json.onnx")
