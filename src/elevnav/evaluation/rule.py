"""How a value model decides in an evaluation: told otherwise than its file's own rule
(`Rule`, `apply_rule`), and the rule a result file records (`decision_rule`)."""

from __future__ import annotations

from typing import NamedTuple

from elevnav.config import override
from elevnav.policies import ValuePolicy
from elevnav.policies.base import Policy
from elevnav.world.config import WorldConfig
from elevnav.world.dynamics import World

__all__ = ["Rule", "apply_rule", "decision_rule"]


class Rule(NamedTuple):
    """How a value model decides in an evaluation where it is told otherwise than its file's
    own rule (None: the file's): a deeper search (depth, beam), what its lookahead knows of
    the crowd, the shield's margin and whether it holds it, and changes (`key=value`) to the
    world an observed lookahead predicts."""

    search: tuple[int, int | None] | None = None
    lookahead_model: str | None = None
    shield_margin: float | None = None
    model_set: tuple[str, ...] = ()
    shield_hold: bool | None = None


def apply_rule(policy: Policy, rule: Rule, cfg: WorldConfig) -> None:
    """Make a value policy decide by `rule`; an observed lookahead predicts its model file's
    world (or `cfg`, the test world, for a policy without one) with the file's `model_set`
    and then `rule.model_set`."""
    if not isinstance(policy, ValuePolicy):
        return
    if rule.search is not None:
        policy.search(*rule.search)
    model = rule.lookahead_model or policy.crowd_model
    if rule.model_set and model == "exact":
        raise ValueError(
            "--model-set changes the world an observed lookahead predicts: give "
            "--lookahead-model observed (the exact one steps the simulator's)"
        )
    if rule.lookahead_model is not None or rule.model_set:
        changes = (*policy.model_set, *rule.model_set) if model != "exact" else ()
        own = override(policy.trained_world or cfg, list(changes))
        policy.predict(model, World(own) if model != "exact" else None)
        policy.model_set = changes
    if rule.shield_margin is not None:
        policy.shield_margin = rule.shield_margin
    if rule.shield_hold is not None:
        policy.shield_hold = rule.shield_hold


def decision_rule(
    policy: Policy,
    shield: bool,
    search: tuple[int, int | None] | None = None,
    lookahead_model: str | None = None,
    shield_margin: float | None = None,
    model_set: list[str] | None = None,
    sense: str = "truth",
    crowds: list[str] | None = None,
    shield_hold: bool | None = None,
) -> dict:
    """How `policy` decides in an evaluation run with `shield` and `search`: for a value
    model also its search depth (`lookahead`, 1: the paper's), `beam`, beep gate and what its
    lookahead knows of the crowd (`lookahead_model`: `exact`, the simulator's hidden state;
    `observed`, what a robot sees)."""
    out: dict = {"shield": shield}
    if isinstance(policy, ValuePolicy):
        depth, beam = search or (policy.depth, policy.beam)
        out |= {"lookahead": depth, "beam": beam, "beep_gate": policy.beep_gate}
        out |= {"lookahead_model": lookahead_model or policy.crowd_model}
        margin = policy.shield_margin if shield_margin is None else shield_margin
        out |= {"shield_margin": margin}
        out |= {"shield_hold": policy.shield_hold if shield_hold is None else shield_hold}
        model = lookahead_model or policy.crowd_model
        changes = (*policy.model_set, *(model_set or ())) if model != "exact" else ()
        if changes:
            out |= {"model_set": list(changes)}
    if crowds:
        out |= {"candidate_crowds": list(crowds)}
    if sense != "truth" or crowds:
        out |= {
            "sense": sense,
            "lookahead_model": "observed"
            if lookahead_model in (None, "exact")
            else lookahead_model,
        }
    return out
