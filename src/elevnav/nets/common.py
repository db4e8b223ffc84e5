"""Pieces the value networks share: input sizes, MLPs and the per-human joint embedding."""

from __future__ import annotations

import torch
from torch import nn

ROBOT_IN = 7
"""Robot features of the holonomic robot (a unicycle's have 9: every network takes
`robot_in`)."""
HUMAN_IN = 7


def mlp(sizes: list[int], last_relu: bool) -> nn.Sequential:
    """Linear layers of `sizes` with ReLU between them (and after the last if `last_relu`)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_relu:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class JointMLP(nn.Module):
    """An MLP on each human's joint state [robot, human] (CrowdNav's per-human input), with
    its first layer split as W_r robot + W_h human so the robot's part is computed once per
    scene instead of once per human (the same function, less work)."""

    def __init__(self, sizes: list[int], last_relu: bool, robot_in: int = ROBOT_IN):
        super().__init__()
        self.robot = nn.Linear(robot_in, sizes[0])
        self.human = nn.Linear(HUMAN_IN, sizes[0], bias=False)
        self.rest = mlp(sizes, last_relu) if len(sizes) > 1 else nn.Identity()
        self.first_relu = len(sizes) > 1 or last_relu

    def forward(self, robot: torch.Tensor, humans: torch.Tensor) -> torch.Tensor:
        """(B, N, sizes[-1]) features of robot (B, robot_in) and humans (B, N, 7)."""
        x = self.human(humans) + self.robot(robot).unsqueeze(1)
        return self.rest(torch.relu(x) if self.first_relu else x)


def masked_softmax(scores: torch.Tensor, mask: torch.Tensor, dim: int) -> torch.Tensor:
    """Softmax of `scores` over `dim` ignoring entries where `mask` is 0; all-zero where a
    scene has no humans at all (the fill is finite, so nothing becomes NaN)."""
    return torch.softmax(scores.masked_fill(mask == 0, -1e9), dim=dim) * mask


def first_nonfinite(net: nn.Module, grads: bool = False) -> str | None:
    """`name = value` of the first parameter (or, with `grads`, gradient) of `net` holding a
    NaN or an infinity, or None when all are finite."""
    for name, p in net.named_parameters():
        t = p.grad if grads else p.detach()
        if t is None:
            continue
        bad = ~torch.isfinite(t)
        if bool(bad.any()):
            value = float(t[bad][0])
            return (
                f"{'the gradient of ' if grads else ''}{name} = {value} "
                f"({int(bad.sum())} of {t.numel()} entries non-finite)"
            )
    return None
