"""Robot policies, all batched over scenes: the ORCA baselines and the value-based policies.

A policy's `act(world, state, rngs)` returns a `Decision` for every scene of a `WorldState`;
`make_policy(name)` builds a baseline by name (`orca`, `orca-beep`), and a model file loads
with `elevnav.models.load_policy`;
`load_policy_or_baseline` loads any of them by name or path.
"""

from __future__ import annotations

from elevnav.policies.base import Decision, Policy
from elevnav.policies.loading import BASELINES, load_policy_or_baseline, make_policy
from elevnav.policies.orca_robot import OrcaBeepPolicy, OrcaPolicy
from elevnav.policies.value import ValuePolicy

__all__ = [
    "Decision",
    "Policy",
    "OrcaPolicy",
    "OrcaBeepPolicy",
    "ValuePolicy",
    "BASELINES",
    "make_policy",
    "load_policy_or_baseline",
]
