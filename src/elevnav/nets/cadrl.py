"""CADRL (Chen et al. 2017) extended to crowds as CrowdNav does: the crowd's value is its
worst pair's."""

from __future__ import annotations

import torch
from torch import nn

from elevnav.nets.common import ROBOT_IN, JointMLP


class CADRL(nn.Module):
    """One MLP values the joint state of the robot and a single human (CrowdNav's sizes:
    150 -> 100 -> 100 -> 1); the value of a crowd is the least of its humans' values (the
    most constraining human decides), and the "attention" is one-hot on that human. With
    nobody present the robot is valued beside a human row of zeros (weights all zero).
    """

    def __init__(self, sizes: tuple[int, ...] = (150, 100, 100), robot_in: int = ROBOT_IN):
        super().__init__()
        self.robot_in = robot_in
        self.pair = JointMLP([*sizes, 1], last_relu=False, robot_in=robot_in)

    def forward(
        self, robot: torch.Tensor, humans: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Value (B, 1) and one-hot weights (B, N) of robot (B, robot_in), humans (B, N, 7) and
        mask (B, N)."""
        m = mask.to(humans.dtype)
        pair = self.pair(robot, humans)[..., 0]
        worst, which = pair.masked_fill(m == 0, torch.finfo(pair.dtype).max).min(1)
        alone = self.pair(robot, torch.zeros_like(humans[:, :1]))[:, 0, 0]
        anyone = m.sum(1) > 0
        value = torch.where(anyone, worst, alone)
        columns = torch.arange(humans.shape[1], device=humans.device)
        weights = (columns == which.unsqueeze(1)).to(humans.dtype) * anyone.unsqueeze(1)
        return value.unsqueeze(1), weights
