"""S4's network: a truncated ResNet-50 (its first three blocks, 3, 4 and 6 bottlenecks, the third
at stride 1; channels scaled by `width`), four extra layers (1x1, then 3x3 stride 2), top-down
connections, and three predictors per map.

Input (B, 3 or 4, H, W) float, H and W multiples of 32: RGB in [0, 1] and, for RGB-D, the
depth channel of `depth_channel`.  Maps at strides 8, 16, 32, 64 and one more halving (at a
320 input: 40, 20, 10, 5, 3).  Output per map: (B, 2 * (1 + n_angles + 5 n_angles), h, w):
for each of the two anchor sides, the background logit, n_angles grasp logits and n_angles x
(t_x, t_y, t_w, t_h, t_theta).
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from binpick.detector.msgd.config import MSGDConfig
from binpick.sim.errors import ConfigError

SIDES = 2  # anchor sides per grid point
DEPTH_SCALE_M = 0.02  # the depth channel: (depth - median) / this, clipped to +-3


def depth_channel(depth: np.ndarray) -> np.ndarray:
    """(H, W) depth m -> (H, W) float32 network input: the offset from the frame's median depth in
    units of 2 cm, clipped to +-3 (nearer is positive); missing depth is 0."""
    valid = np.isfinite(depth) & (depth > 0)
    if not valid.any():
        return np.zeros(depth.shape, np.float32)
    med = float(np.median(depth[valid]))
    return np.where(valid, np.clip((med - depth) / DEPTH_SCALE_M, -3, 3), 0).astype(np.float32)


class ConvBNReLU(nn.Sequential):
    def __init__(self, c_in: int, c_out: int, k: int = 1, s: int = 1) -> None:
        super().__init__(nn.Conv2d(c_in, c_out, k, s, k // 2, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class Bottleneck(nn.Module):
    """ResNet bottleneck: 1x1, 3x3 (stride s), 1x1 with a projected shortcut where the shape changes."""

    def __init__(self, c_in: int, mid: int, c_out: int, s: int = 1) -> None:
        super().__init__()
        self.body = nn.Sequential(ConvBNReLU(c_in, mid, 1), ConvBNReLU(mid, mid, 3, s),
                                  nn.Conv2d(mid, c_out, 1, bias=False), nn.BatchNorm2d(c_out))
        self.short = (nn.Sequential(nn.Conv2d(c_in, c_out, 1, s, bias=False), nn.BatchNorm2d(c_out))
                      if s != 1 or c_in != c_out else nn.Identity())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(self.body(x) + self.short(x))


def _block(c_in: int, mid: int, c_out: int, n: int, s: int) -> nn.Sequential:
    return nn.Sequential(Bottleneck(c_in, mid, c_out, s), *(Bottleneck(c_out, mid, c_out) for _ in range(n - 1)))


class MSGD(nn.Module):
    WEIGHTS_FORMAT = "binpick-msgd-1"

    def __init__(self, cfg: MSGDConfig) -> None:
        super().__init__()
        self.cfg = cfg

        def c(n: int) -> int:
            return max(8, int(round(n * cfg.width / 8)) * 8)

        self.in_channels = 4 if cfg.rgbd else 3
        self.stem = nn.Sequential(ConvBNReLU(self.in_channels, c(64), 7, 2), nn.MaxPool2d(3, 2, 1))
        self.block1 = _block(c(64), c(64), c(256), 3, 1)
        self.block2 = _block(c(256), c(128), c(512), 4, 2)
        self.block3 = _block(c(512), c(256), c(1024), 6, 1)  # S4: stride 1 here, the map stays at stride 8
        extra_in = [c(1024), c(512), c(512), c(256)]
        extra_out = [c(512), c(512), c(256), c(256)]
        self.extras = nn.ModuleList(nn.Sequential(ConvBNReLU(i, o // 2, 1), ConvBNReLU(o // 2, o, 3, 2))
                                    for i, o in zip(extra_in, extra_out, strict=True))
        unified = c(256)
        self.lateral = nn.ModuleList(ConvBNReLU(ch, unified, 1) for ch in [c(1024), *extra_out])
        merged = 2 * unified if cfg.top_down else unified
        self.smooth = nn.ModuleList(ConvBNReLU(unified if k >= 3 else merged, unified, 3) for k in range(5))
        A = cfg.n_angles
        self.per_side = 1 + A + 5 * A
        self.bg = nn.ModuleList(nn.Conv2d(unified, SIDES, 3, padding=1) for _ in range(5))
        self.grasp = nn.ModuleList(nn.Conv2d(unified, SIDES * A, 3, padding=1) for _ in range(5))
        self.box = nn.ModuleList(nn.Conv2d(unified, SIDES * 5 * A, 3, padding=1) for _ in range(5))
        prior = math.log(0.01 / 0.99)
        for head in (*self.bg, *self.grasp):
            head.bias.data[:] = prior

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        check_input(x, self.cfg)
        feats = [self.block3(self.block2(self.block1(self.stem(x))))]
        for extra in self.extras:
            feats.append(extra(feats[-1]))
        lat = [lateral(f) for lateral, f in zip(self.lateral, feats, strict=True)]
        out: list[torch.Tensor | None] = [None] * 5
        out[4], out[3] = self.smooth[4](lat[4]), self.smooth[3](lat[3])
        for k in (2, 1, 0):  # top-down: the coarser map, upsampled 2x, joins the finer one
            x_k = lat[k]
            if self.cfg.top_down:
                x_k = torch.cat([F.interpolate(out[k + 1], size=x_k.shape[2:], mode="nearest"), x_k], 1)
            out[k] = self.smooth[k](x_k)
        maps = []
        for k, f in enumerate(out):
            b, g, t = self.bg[k](f), self.grasp[k](f), self.box[k](f)
            B, _, h, w = f.shape
            per = [b.reshape(B, SIDES, 1, h, w), g.reshape(B, SIDES, -1, h, w), t.reshape(B, SIDES, -1, h, w)]
            maps.append(torch.cat(per, 2).reshape(B, SIDES * self.per_side, h, w))
        return maps


def check_input(x: torch.Tensor, cfg: MSGDConfig) -> None:
    channels = 4 if cfg.rgbd else 3
    if x.ndim != 4 or x.shape[1] != channels or not x.is_floating_point():
        raise ConfigError(f"msgd input must be float (B, {channels}, H, W), got {tuple(x.shape)} {x.dtype}")
    if x.shape[2] % 32 or x.shape[3] % 32:
        raise ConfigError(f"image height and width must be multiples of 32, got {tuple(x.shape[2:])}")


def flatten(maps: list[torch.Tensor], cfg: MSGDConfig) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per group (the order of anchors.anchor_groups): background logits (B, N), grasp logits
    (B, N, A) and regression (B, N, A, 5)."""
    A, B = cfg.n_angles, maps[0].shape[0]
    flat = []
    for m in maps:
        h, w = m.shape[2:]
        flat.append(m.reshape(B, SIDES, -1, h * w).permute(0, 3, 1, 2).reshape(B, h * w * SIDES, -1))
    x = torch.cat(flat, 1)
    return x[..., 0], x[..., 1:1 + A], x[..., 1 + A:].reshape(B, -1, A, 5)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
