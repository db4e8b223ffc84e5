"""NavFormer (the paper's Fig. 5): channel attention from a transformer encoder."""

from __future__ import annotations

import math

import torch
from torch import nn

from elevnav.nets.common import ROBOT_IN, JointMLP, masked_softmax, mlp


class EncoderLayer(nn.Module):
    """A post-norm transformer encoder layer (Vaswani et al.; PyTorch's default layout),
    written with plain matrix products: for 5-8 tokens this is several times faster on a CPU
    than `nn.TransformerEncoderLayer`'s fused attention, forward and backward."""

    def __init__(self, d: int, heads: int, feedforward: int):
        super().__init__()
        if d % heads:
            raise ValueError(f"embedding size {d} is not divisible by {heads} heads")
        self.heads = heads
        self.qkv = nn.Linear(d, 3 * d)
        self.out = nn.Linear(d, d)
        self.ff = mlp([d, feedforward, d], last_relu=False)
        self.norm1 = nn.LayerNorm(d)
        self.norm2 = nn.LayerNorm(d)

    def forward(self, x: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
        """Encode tokens x (B, N, d); `keep` (B, 1, 1, N) is 1 for keys that may be attended."""
        b, n, d = x.shape
        h = self.heads
        q, k, v = self.qkv(x).view(b, n, 3, h, d // h).permute(2, 0, 3, 1, 4)
        scores = (q @ k.transpose(-1, -2)) * (1.0 / math.sqrt(d // h))
        attn = torch.softmax(scores.masked_fill(keep == 0, -1e9), dim=-1)
        mixed = (attn @ v).transpose(1, 2).reshape(b, n, d)
        x = self.norm1(x + self.out(mixed))
        return self.norm2(x + self.ff(x))


class NavFormer(nn.Module):
    """Per human, an MLP turns the joint state into features e_i (d channels); a transformer
    encoder over the human tokens yields, through a linear head, one weight per human and
    channel (softmaxed over present humans, channel by channel); the weighted features are
    summed over humans, the robot state is concatenated, and a final MLP gives the value.

    The paper gives no sizes; ours keep the cost of a SARL step: d = 64, 4 heads, one encoder
    layer with a 128-wide feed-forward, and the final MLP of SARL (150 -> 100 -> 100 -> 1).
    """

    def __init__(
        self,
        embed: tuple[int, ...] = (150, 64),
        heads: int = 4,
        layers: int = 1,
        feedforward: int = 128,
        head: tuple[int, ...] = (150, 100, 100),
        robot_in: int = ROBOT_IN,
    ):
        super().__init__()
        d = embed[-1]
        self.robot_in = robot_in
        self.embed = JointMLP(list(embed), last_relu=True, robot_in=robot_in)
        self.encoder = nn.ModuleList(EncoderLayer(d, heads, feedforward) for _ in range(layers))
        self.channel_weights = nn.Linear(d, d)
        self.head = mlp([d + robot_in, *head, 1], last_relu=False)

    def forward(
        self, robot: torch.Tensor, humans: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Value (B, 1) and per-human attention (B, N, the mean over channels) of robot
        (B, robot_in), humans (B, N, 7) and mask (B, N)."""
        m = mask.to(humans.dtype)
        e = self.embed(robot, humans)
        # In a scene with no humans every key is masked: the finite fill keeps attention
        # defined (uniform), and the channel weights below are zero there anyway.
        keep = m[:, None, None, :]
        z = e
        for layer in self.encoder:
            z = layer(z, keep)
        weights = masked_softmax(self.channel_weights(z), m.unsqueeze(-1), dim=1)
        crowd = (weights * e).sum(1)
        return self.head(torch.cat([robot, crowd], -1)), weights.mean(-1)
