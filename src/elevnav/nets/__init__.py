"""Value networks V(robot, humans, mask) -> (value (B, 1), attention weights (B, N)).

Each is a plain `torch.nn.Module` registered by name; `make_network(name, **kwargs)` builds one.
"""

from __future__ import annotations

from typing import Any

import torch

from elevnav.errors import NonFiniteError
from elevnav.nets.cadrl import CADRL
from elevnav.nets.common import HUMAN_IN, ROBOT_IN, first_nonfinite
from elevnav.nets.navformer import NavFormer
from elevnav.nets.sarl import SARL

__all__ = [
    "NETWORKS",
    "FUSED",
    "make_network",
    "CADRL",
    "SARL",
    "NavFormer",
    "ROBOT_IN",
    "HUMAN_IN",
    "NonFiniteError",
    "first_nonfinite",
]

NETWORKS: dict[str, type[torch.nn.Module]] = {"cadrl": CADRL, "sarl": SARL, "navformer": NavFormer}
FUSED = frozenset({"sarl", "navformer"})
"""The registered networks that have a fused SGD step and forward (`elevnav.nets.fused`),
in their default sizes."""


def make_network(name: str, **kwargs: Any) -> torch.nn.Module:
    """The registered network `name` built with `kwargs`."""
    if name not in NETWORKS:
        raise ValueError(f"unknown network {name!r}; choose one of {sorted(NETWORKS)}")
    return NETWORKS[name](**kwargs)
