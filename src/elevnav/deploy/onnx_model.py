"""The value network as an ONNX file, and a value policy that runs it with onnxruntime.

`export_onnx(model, out)` writes the network of a model file with inputs `robot` (B, R),
`humans` (B, N, 7) and `mask` (B, N) int8, dynamic in B and N, and outputs `value` (B, 1)
and `attention` (B, N). The file's metadata (`elevnav`, JSON) holds what a robot needs to
use it: the world config (kinematics and the unicycle's step model included), the action set,
the discount, the feature names and the source model's weights digest. `load_onnx_policy(path)`
builds the same one-step-lookahead `ValuePolicy` on it: the network is the only part that
changes.

onnx and onnxruntime are an optional extra: `pip install -e ".[onnx]"`.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from elevnav.io import write_bytes_atomic
from elevnav.models import (
    ModelFileError,
    apply_decision,
    decision_of,
    load_model,
    trained_gate,
)
from elevnav.policies.value import ValuePolicy
from elevnav.world.config import WorldConfig, saved_world
from elevnav.world.dynamics import HUMAN_FEATURES, robot_features
from elevnav.world.geometry import MOVE_COLUMNS, move_table

__all__ = [
    "FORMAT",
    "TOLERANCE",
    "export_onnx",
    "mismatch",
    "OnnxValue",
    "load_onnx_policy",
    "onnx_metadata",
]

FORMAT = "elevnav-onnx"
VERSION = 2
"""2: the metadata records `graph_sha256`, checked on every load (1 had no integrity check)."""
OPSET = 17
INPUTS = ("robot", "humans", "mask")
OUTPUTS = ("value", "attention")
TOLERANCE = 1e-5
"""Largest |onnxruntime - PyTorch| difference an export accepts on its check states, scaled
by the output where it exceeds 1 (both runtimes compute in float32, summing in their own
orders: a value of 50 differs by a few units in its last place, ~1e-5)."""


def _require(module: str) -> Any:
    try:
        return __import__(module)
    except ImportError:
        raise ImportError(
            f"{module} is not installed: ONNX export and inference need the optional extra "
            f'(pip install -e ".[onnx]")'
        ) from None


def _session(path_or_bytes: str | Path | bytes, threads: int) -> Any:
    ort = _require("onnxruntime")
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    # Basic graph rewrites only: the extended ones (SkipLayerNormalization, fused MatMuls)
    # make these small networks slower on a CPU (benchmarks/onnx_decision.py: 0.93 against
    # 1.11 ms a decision at 8 humans; README, decision time).
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_BASIC
    source = path_or_bytes if isinstance(path_or_bytes, bytes) else str(path_or_bytes)
    return ort.InferenceSession(source, options, providers=["CPUExecutionProvider"])


def _check_states(robot_in: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """Random states (B = 64, N = 6, standard normal features, a few humans masked out) to
    compare the two runtimes."""
    rng = np.random.default_rng(seed)
    b, n = 64, 6
    robot = rng.standard_normal((b, robot_in)).astype(np.float32)
    humans = rng.standard_normal((b, n, len(HUMAN_FEATURES))).astype(np.float32)
    mask = (rng.random((b, n)) < 0.8).astype(np.int8)
    mask[:, 0] = 1
    return robot, humans, mask


def export_onnx(model: str | Path, out: str | Path) -> dict[str, Any]:
    """Write the value network of model file `model` to `out` (atomically) as ONNX; returns
    the metadata written. The export is checked: onnxruntime must give PyTorch's values on
    random states to within TOLERANCE, or nothing is written."""
    import torch

    onnx = _require("onnx")
    _require("onnxruntime")
    net, meta = load_model(model)
    world = saved_world(meta["world"], f"{Path(model).name} world")
    features = robot_features(world)
    robot, humans, mask = _check_states(len(features))
    dynamic = {"robot": {0: "batch"}, "value": {0: "batch"}}
    dynamic |= {k: {0: "batch", 1: "humans"} for k in ("humans", "mask", "attention")}
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tracer's notes on shape arithmetic
        torch.onnx.export(
            net,
            (torch.from_numpy(robot), torch.from_numpy(humans), torch.from_numpy(mask)),
            Path(tmp) / "net.onnx",
            input_names=list(INPUTS),
            output_names=list(OUTPUTS),
            dynamic_axes=dynamic,
            opset_version=OPSET,
            dynamo=False,
        )
        proto = onnx.load(str(Path(tmp) / "net.onnx"))
    info = {
        "format": FORMAT,
        "version": VERSION,
        "network": meta["network"],
        "network_kwargs": meta.get("network_kwargs", {}),
        "n_actions": int(meta["n_actions"]),
        "beep_gate": trained_gate(meta),
        "decision": decision_of(meta, str(model)),
        "discount": world.discount,
        "world": meta["world"],
        "kinematics": world.kinematics,
        "unicycle_step": world.unicycle_step,
        "moves": move_table(world).tolist(),
        "move_columns": list(MOVE_COLUMNS[world.kinematics]),
        "actions": "action a = move + 17 * beep; a move's row of `moves` as `move_columns`",
        "robot_features": list(features),
        "human_features": list(HUMAN_FEATURES),
        "inputs": {"robot": "float32 (B, R)", "humans": "float32 (B, N, 7)", "mask": "int8 (B, N)"},
        "outputs": {"value": "float32 (B, 1)", "attention": "float32 (B, N)"},
        "source_weights_sha256": meta.get("weights_sha256"),
        "graph_sha256": graph_sha256(proto),
    }
    entry = proto.metadata_props.add()
    entry.key, entry.value = "elevnav", json.dumps(info)
    proto.producer_name = "elevnav"
    onnx.checker.check_model(proto)
    data = proto.SerializeToString()
    got = _session(data, threads=1).run(None, dict(zip(INPUTS, (robot, humans, mask))))
    with torch.no_grad():
        want = net(torch.from_numpy(robot), torch.from_numpy(humans), torch.from_numpy(mask))
    diff = max(float(mismatch(g, w.numpy())) for g, w in zip(got, want))
    if not diff <= TOLERANCE:
        raise RuntimeError(
            f"the ONNX export of {model} differs from PyTorch by {diff:.3g} (> {TOLERANCE}); "
            f"nothing was written"
        )
    write_bytes_atomic(Path(out), data)
    return info


def graph_sha256(proto: Any) -> str:
    """The SHA-256 of an ONNX model's graph (its nodes and every weight), not its metadata."""
    return hashlib.sha256(proto.graph.SerializeToString(deterministic=True)).hexdigest()


def mismatch(got: np.ndarray, want: np.ndarray) -> float:
    """The largest |got - want|, relative where |want| > 1 (compare with TOLERANCE)."""
    return float((np.abs(got - want) / np.maximum(1.0, np.abs(want))).max())


def onnx_metadata(path: str | Path) -> dict[str, Any]:
    """The `elevnav` metadata of an exported file; a clear error for any other file."""
    onnx = _require("onnx")
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"ONNX file {path} does not exist")
    try:
        proto = onnx.load(str(path), load_external_data=False)
    except Exception as err:  # protobuf's DecodeError and friends
        raise ModelFileError(f"{path} is not an ONNX file or is damaged ({err})") from None
    props = {p.key: p.value for p in proto.metadata_props}
    if "elevnav" not in props:
        raise ModelFileError(f"{path} is an ONNX file but not one elevnav exported")
    try:
        info = json.loads(props["elevnav"])
    except (json.JSONDecodeError, RecursionError) as err:
        raise ModelFileError(f"{path}: its elevnav metadata is not JSON ({err})") from None
    if not isinstance(info, dict) or info.get("format") != FORMAT:
        raise ModelFileError(f"{path}: not elevnav ONNX metadata")
    if info.get("version") != VERSION:
        raise ModelFileError(
            f"{path}: elevnav ONNX version {info.get('version')!r} is not {VERSION} (an export "
            f"from before weights were checked: export the model again)"
        )
    if info.get("graph_sha256") != graph_sha256(proto):
        raise ModelFileError(
            f"{path} is damaged: its graph's SHA-256 differs from the one its metadata records"
        )
    for key, kind in (("world", dict), ("n_actions", int), ("beep_gate", bool)):
        value = info.get(key)
        if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
            raise ModelFileError(
                f"{path}: metadata field {key!r} must be a {kind.__name__}, got {value!r}"
            )
    if info["n_actions"] not in (17, 34):
        raise ModelFileError(f"{path}: metadata n_actions = {info['n_actions']} is not 17 or 34")
    return info


class OnnxValue:
    """V (B,) of float32 robot (B, R), humans (B, N, 7), mask (B, N) through onnxruntime."""

    def __init__(self, path: str | Path, threads: int = 1):
        self.path = Path(path)
        self.session = _session(self.path, threads)

    def __call__(self, robot: np.ndarray, humans: np.ndarray, mask: np.ndarray) -> np.ndarray:
        feed = {"robot": robot, "humans": humans, "mask": mask.astype(np.int8, copy=False)}
        return self.session.run(["value"], feed)[0][:, 0]


def load_onnx_policy(
    path: str | Path, shield: bool = True, threads: int = 1
) -> tuple[ValuePolicy, WorldConfig]:
    """The greedy value policy of an exported ONNX file (network run by onnxruntime on
    `threads` threads) and the world it was trained in."""
    info = onnx_metadata(path)
    world = saved_world(info["world"], f"{Path(path).name} world")
    value = OnnxValue(path, threads)
    gate = info["beep_gate"]
    policy = ValuePolicy(
        None, info["n_actions"], world.discount, shield=shield, value=value, beep_gate=gate
    )
    policy.trained_world = world
    apply_decision(policy, world, decision_of(info, str(path)))
    return policy, world
