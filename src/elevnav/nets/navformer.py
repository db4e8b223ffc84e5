"""NavFormer (the paper's Fig. 5): channel attention from a transformer encoder."""

from __future__ import annotations

import torch
from torch import nn

from elevnav.nets.common import HUMAN_IN, ROBOT_IN, joint_input, masked_softmax, mlp


class NavFormer(nn.Module):
    """Per human, an MLP turns the joint state into features e_i (d channels); a transformer
    encoder over the human tokens yields, through a linear head, one weight per human and
    channel (softmaxed over present humans, channel by channel); the weighted features are
    summed over humans, the robot state is concatenated, and a final MLP gives the value.

    The paper gives no sizes; ours keep the cost of a SARL step: d = 64, 4 heads, one encoder
    layer with a 128-wide feed-forward, and the final MLP of SARL (150 -> 100 -> 100 -> 1).
    """

    def __init__(self, embed: tuple[int, ...] = (150, 64), heads: int = 4, layers: int = 1,
                 feedforward: int = 128, head: tuple[int, ...] = (150, 100, 100)):
        super().__init__()
        d = embed[-1]
        self.embed = mlp([ROBOT_IN + HUMAN_IN, *embed], last_relu=True)
        layer = nn.TransformerEncoderLayer(d, heads, feedforward, dropout=0.0, batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.channel_weights = nn.Linear(d, d)
        self.head = mlp([d + ROBOT_IN, *head, 1], last_relu=False)

    def forward(self, robot: torch.Tensor, humans: torch.Tensor,
                mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Value (B, 1) and per-human attention (B, N, the mean over channels) of robot (B, 7),
        humans (B, N, 7) and mask (B, N)."""
        m = mask.to(humans.dtype)
        e = self.embed(joint_input(robot, humans))
        # A scene with no humans keeps one (zeroed) token so attention stays defined.
        empty = m.sum(1, keepdim=True) == 0
        pad = (m == 0) & ~(empty & (torch.arange(m.shape[1], device=m.device) == 0))
        z = self.encoder(e, src_key_padding_mask=pad)
        weights = masked_softmax(self.channel_weights(z), m.unsqueeze(-1), dim=1)
        crowd = (weights * e).sum(1)
        return self.head(torch.cat([robot, crowd], -1)), weights.mean(-1)
