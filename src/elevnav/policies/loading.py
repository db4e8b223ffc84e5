"""The one loader of a policy by name: a baseline, a model file (.zip) or an exported .onnx.

`elevnav evaluate`, `render`, `demo`, the benchmarks and `elevnav.robot.Navigator` all load
through `load_policy_or_baseline`. A `.onnx` file loads without importing PyTorch.
"""

from __future__ import annotations

from pathlib import Path

from elevnav.policies.base import Policy
from elevnav.policies.orca_robot import OrcaBeepPolicy, OrcaPolicy
from elevnav.world.config import WorldConfig, preset

__all__ = ["BASELINES", "make_policy", "load_policy_or_baseline"]

BASELINES: dict[str, type] = {"orca": OrcaPolicy, "orca-beep": OrcaBeepPolicy}


def make_policy(name: str) -> Policy:
    """The baseline policy registered as `name`."""
    if name not in BASELINES:
        raise ValueError(f"unknown policy {name!r}; baselines are {sorted(BASELINES)}")
    return BASELINES[name]()


def load_policy_or_baseline(
    name: str, world_cfg: WorldConfig | None = None, shield: bool = True
) -> tuple[Policy, WorldConfig, str]:
    """A baseline by name (on `world_cfg` or the paper preset) or a model file, .zip or an
    exported .onnx (on its own world, with or without the safety shield); returns (policy,
    world config, display name)."""
    if name in BASELINES:
        return make_policy(name), world_cfg or preset("paper"), name
    if name.endswith(".onnx"):
        from elevnav.deploy.onnx_model import load_onnx_policy

        policy, cfg = load_onnx_policy(name, shield=shield)
    else:
        from elevnav.models import load_policy

        policy, cfg = load_policy(name, shield=shield)
    return policy, world_cfg or cfg, Path(name).stem
