"""S3's channel-then-spatial attention (CBAM-style), placed between the neck and the head on
the highest-resolution neck output.

Channel: a = sigmoid(MLP(avgpool(x)) + MLP(maxpool(x))) with one shared MLP (C -> C/r -> C),
x' = a * x.  Spatial: s = sigmoid(Conv7x7([mean_c(x'), max_c(x')])), out = s * x'.
Shapes are kept: (B, C, H, W) in, (B, C, H, W) out.
"""

from __future__ import annotations

import torch
from torch import nn

from binpick.sim.errors import ConfigError


class ChannelSpatialAttention(nn.Module):
    def __init__(self, channels: int, reduction: int = 16, kernel: int = 7) -> None:
        super().__init__()
        if channels < 1 or reduction < 1 or kernel % 2 == 0:
            raise ConfigError(f"need channels >= 1, reduction >= 1 and an odd kernel, got {channels}, "
                              f"{reduction}, {kernel}")
        hidden = max(4, channels // reduction)
        self.mlp = nn.Sequential(nn.Conv2d(channels, hidden, 1, bias=False), nn.ReLU(inplace=True),
                                 nn.Conv2d(hidden, channels, 1, bias=False))
        self.spatial = nn.Conv2d(2, 1, kernel, padding=kernel // 2, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = torch.sigmoid(self.mlp(x.mean((2, 3), keepdim=True)) + self.mlp(x.amax((2, 3), keepdim=True)))
        x = x * a
        s = torch.sigmoid(self.spatial(torch.cat([x.mean(1, keepdim=True), x.amax(1, keepdim=True)], 1)))
        return x * s
