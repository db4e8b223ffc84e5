"""Gymnasium environments: `elevnav/ElevatorEntry-v0` and its native vector version."""

from __future__ import annotations

import gymnasium as gym

from elevnav.envs.elevator import ElevatorEntryEnv, ElevatorEntryVectorEnv

__all__ = ["ElevatorEntryEnv", "ElevatorEntryVectorEnv", "ENV_ID", "register_envs"]

ENV_ID = "elevnav/ElevatorEntry-v0"


def register_envs() -> None:
    """Register `elevnav/ElevatorEntry-v0` (idempotent); `import elevnav` does this."""
    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="elevnav.envs.elevator:ElevatorEntryEnv",
        vector_entry_point="elevnav.envs.elevator:ElevatorEntryVectorEnv",
    )
