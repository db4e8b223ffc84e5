"""Pieces the value networks share: input sizes, MLPs and the joint per-human input."""

from __future__ import annotations

import torch
from torch import nn

ROBOT_IN = 7
HUMAN_IN = 7


def mlp(sizes: list[int], last_relu: bool) -> nn.Sequential:
    """Linear layers of `sizes` with ReLU between them (and after the last if `last_relu`)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_relu:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def joint_input(robot: torch.Tensor, humans: torch.Tensor) -> torch.Tensor:
    """(B, N, 14): each human's features beside the robot's (CrowdNav's joint state)."""
    b, n, _ = humans.shape
    return torch.cat([robot.unsqueeze(1).expand(b, n, robot.shape[-1]), humans], dim=-1)


def masked_softmax(scores: torch.Tensor, mask: torch.Tensor, dim: int) -> torch.Tensor:
    """Softmax of `scores` over `dim` ignoring entries where `mask` is 0; all-zero where a
    scene has no humans at all."""
    scores = scores.masked_fill(mask == 0, -1e9)
    weights = torch.softmax(scores, dim=dim) * mask
    return weights / weights.sum(dim=dim, keepdim=True).clamp_min(1e-12)
