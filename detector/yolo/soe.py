"""S0's small-object enhancement of the stride-4 map (eqs. 5-8).

R = sum_k softmax(alpha)_k Upsample(psi_k(F_k)) over P2-P5 (receptive-field balanced fusion);
B = sigmoid(Conv([R, dR/dx, dR/dy])) with fixed Sobel kernels, R_b = R (1 + lambda_b B);
C_s = sigmoid(W2 SiLU(W1 GAP(R_b)) + eta mean(z)) with the batch's small-object share z
during training only; the head then sees R_b * C_s.  Each stage is switched by SOEConfig.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from binpick.detector.yolo.config import ModelConfig
from binpick.detector.yolo.layers import Conv

SOBEL_X = torch.tensor([[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0], [-1.0, 0.0, 1.0]]) / 8.0


class SmallObjectEnhancer(nn.Module):
    def __init__(self, cfg: ModelConfig, channels: list[int]) -> None:
        super().__init__()
        self.soe = soe = cfg.soe
        c = channels[0]
        if soe.fusion:
            self.align = nn.ModuleList(Conv(ch, c, 1) for ch in channels)
            self.alpha = nn.Parameter(torch.zeros(len(channels)))
        if soe.boundary_attention:
            kernel = torch.stack([SOBEL_X, SOBEL_X.T])[:, None].repeat(c, 1, 1, 1)  # (2c, 1, 3, 3), fixed
            self.register_buffer("sobel", kernel, persistent=False)
            self.edge = nn.Conv2d(3 * c, 1, 3, padding=1)
        if soe.scale_calibration:
            self.w1, self.w2 = nn.Conv2d(c, max(8, c // 4), 1), nn.Conv2d(max(8, c // 4), c, 1)
            self.eta = nn.Parameter(torch.zeros(1))

    def forward(self, feats: list[torch.Tensor], small_prior: torch.Tensor | None = None) -> list[torch.Tensor]:
        r = feats[0]
        if self.soe.fusion:  # sum_k w_k Up(psi_k(F_k)), upsampled coarse to fine: one full-size add per level
            w = self.alpha.softmax(0)
            r = w[-1] * self.align[-1](feats[-1])
            for k in range(len(feats) - 2, -1, -1):
                r = F.interpolate(r, size=feats[k].shape[2:], mode="nearest") + w[k] * self.align[k](feats[k])
        if self.soe.boundary_attention:
            grads = F.conv2d(r, self.sobel, padding=1, groups=r.shape[1])  # (B, 2C, H, W): d/dx, d/dy per channel
            gx, gy = grads[:, 0::2], grads[:, 1::2]
            boundary = torch.sigmoid(self.edge(torch.cat([r, gx, gy], 1)))
            r = r * (1.0 + self.soe.lambda_b * boundary)
        if self.soe.scale_calibration:
            z = self.w2(F.silu(self.w1(r.mean((2, 3), keepdim=True))))
            if self.training and small_prior is not None:
                z = z + self.eta * small_prior
            r = r * torch.sigmoid(z)
        return [r, *feats[1:]]
