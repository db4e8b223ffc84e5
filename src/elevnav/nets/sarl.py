"""SARL (Chen et al. 2019), with CrowdNav's dimensions."""

from __future__ import annotations

import torch
from torch import nn

from elevnav.nets.common import ROBOT_IN, JointMLP, masked_softmax, mlp


class SARL(nn.Module):
    """Socially attentive value network.

    Per human: mlp1 (joint state -> 150 -> 100, ReLU) gives e_i, mlp2 (100 -> 100 -> 50) the
    features h_i; attention scores from [e_i, mean_j e_j] (200 -> 100 -> 100 -> 1), softmaxed
    over present humans; the weighted sum of h_i beside the robot state goes through mlp3
    (-> 150 -> 100 -> 100 -> 1).
    """

    def __init__(
        self,
        mlp1: tuple[int, ...] = (150, 100),
        mlp2: tuple[int, ...] = (100, 50),
        attention: tuple[int, ...] = (100, 100),
        mlp3: tuple[int, ...] = (150, 100, 100),
        robot_in: int = ROBOT_IN,
    ):
        super().__init__()
        self.robot_in = robot_in
        self.mlp1 = JointMLP(list(mlp1), last_relu=True, robot_in=robot_in)
        self.mlp2 = mlp([mlp1[-1], *mlp2], last_relu=False)
        # The attention's first layer on [e_i, mean_j e_j], split in its two halves so the
        # mean's half runs once per scene.
        self.attention_e = nn.Linear(mlp1[-1], attention[0])
        self.attention_mean = nn.Linear(mlp1[-1], attention[0], bias=False)
        self.attention = mlp([*attention, 1], last_relu=False)
        self.mlp3 = mlp([mlp2[-1] + robot_in, *mlp3, 1], last_relu=False)

    def forward(
        self, robot: torch.Tensor, humans: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Value (B, 1) and attention weights (B, N) of robot (B, robot_in), humans (B, N, 7) and
        mask (B, N)."""
        m = mask.to(humans.dtype)
        e = self.mlp1(robot, humans)
        h = self.mlp2(e)
        mean = (e * m.unsqueeze(-1)).sum(1) / m.sum(1, keepdim=True).clamp_min(1.0)
        a = torch.relu(self.attention_e(e) + self.attention_mean(mean).unsqueeze(1))
        scores = self.attention(a).squeeze(-1)
        weights = masked_softmax(scores, m, dim=1)
        crowd = (weights.unsqueeze(-1) * h).sum(1)
        return self.mlp3(torch.cat([robot, crowd], -1)), weights
