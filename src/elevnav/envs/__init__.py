"""Gymnasium environments: `elevnav/ElevatorEntry-v0`, `elevnav/ElevatorExit-v0` (the same
env with `task="exit"`) and their native vector versions."""

from __future__ import annotations

import gymnasium as gym

from elevnav.envs.elevator import ElevatorEntryEnv, ElevatorEntryVectorEnv

__all__ = [
    "ElevatorEntryEnv",
    "ElevatorEntryVectorEnv",
    "ENV_ID",
    "EXIT_ENV_ID",
    "ENV_IDS",
    "register_envs",
]

ENV_ID = "elevnav/ElevatorEntry-v0"
EXIT_ENV_ID = "elevnav/ElevatorExit-v0"
ENV_IDS = {"entry": ENV_ID, "exit": EXIT_ENV_ID}
"""The registered env of each `WorldConfig.task`."""


def register_envs() -> None:
    """Register both envs (idempotent); `import elevnav` does this."""
    for task, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="elevnav.envs.elevator:ElevatorEntryEnv",
                vector_entry_point="elevnav.envs.elevator:ElevatorEntryVectorEnv",
                kwargs={} if task == "entry" else {"task": task},
            )
