"""YOLOv8-style anchor-free detector: backbone, PAN neck (optionally down to P2), optional S0
enhancement or S3 attention, and a decoupled DFL head (or S1's YOLOX head).  Input (B, 3, H, W)
float in [0, 1], H and W multiples of 32."""

from __future__ import annotations

import math

import torch
from torch import nn

from binpick.detector.yolo.config import ModelConfig
from binpick.detector.yolo.csam import ChannelSpatialAttention
from binpick.detector.yolo.layers import SPPF, C2f, Conv
from binpick.detector.yolo.soe import SmallObjectEnhancer
from binpick.detector.yolo.yolox import YOLOXHead, decode_yolox, flatten_yolox, grid_cells
from binpick.sim.errors import ConfigError


class Backbone(nn.Module):
    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        c, d = cfg.channels, cfg.depth
        self.stem = nn.Sequential(Conv(3, c(64), 3, 2), Conv(c(64), c(128), 3, 2), C2f(c(128), c(128), d(3), True))
        self.p3 = nn.Sequential(Conv(c(128), c(256), 3, 2), C2f(c(256), c(256), d(6), True))
        self.p4 = nn.Sequential(Conv(c(256), c(512), 3, 2), C2f(c(512), c(512), d(6), True))
        self.p5 = nn.Sequential(Conv(c(512), c(1024), 3, 2), C2f(c(1024), c(1024), d(3), True),
                                SPPF(c(1024), c(1024)))

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        p2 = self.stem(x)
        p3 = self.p3(p2)
        p4 = self.p4(p3)
        return [p2, p3, p4, self.p5(p4)]


class Neck(nn.Module):
    """Top-down then bottom-up path aggregation over P3-P5 (and P2 for the P2 variant)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        c, n = cfg.channels, cfg.depth(3)
        self.with_p2 = cfg.has_p2
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        self.td4 = C2f(c(1024) + c(512), c(512), n)
        self.td3 = C2f(c(512) + c(256), c(256), n)
        if self.with_p2:
            self.td2 = C2f(c(256) + c(128), c(128), n)
            self.down2 = Conv(c(128), c(128), 3, 2)
            self.bu3 = C2f(c(128) + c(256), c(256), n)
        self.down3 = Conv(c(256), c(256), 3, 2)
        self.bu4 = C2f(c(256) + c(512), c(512), n)
        self.down4 = Conv(c(512), c(512), 3, 2)
        self.bu5 = C2f(c(512) + c(1024), c(1024), n)
        self.out_channels = ([c(128)] if self.with_p2 else []) + [c(256), c(512), c(1024)]

    def forward(self, feats: list[torch.Tensor]) -> list[torch.Tensor]:
        p2, p3, p4, p5 = feats
        t4 = self.td4(torch.cat([self.up(p5), p4], 1))
        t3 = self.td3(torch.cat([self.up(t4), p3], 1))
        outs = []
        if self.with_p2:
            o2 = self.td2(torch.cat([self.up(t3), p2], 1))
            t3 = self.bu3(torch.cat([self.down2(o2), t3], 1))
            outs.append(o2)
        o4 = self.bu4(torch.cat([self.down3(t3), t4], 1))
        o5 = self.bu5(torch.cat([self.down4(o4), p5], 1))
        return outs + [t3, o4, o5]


class DetectHead(nn.Module):
    """Decoupled head per level: a localization tower whose last 1x1 conv gives the box
    distribution (4 * reg_max) and, for S0, the boundary-reliability logit and the grasp-centre
    correction (du, dv in stride units; eqs. 9, 11), and a class tower (num_classes logits).
    Output per level: (B, 4 * reg_max + num_classes + aux, H / s, W / s)."""

    def __init__(self, cfg: ModelConfig, channels: list[int]) -> None:
        super().__init__()
        nc, reg, aux = cfg.num_classes, cfg.reg_max, cfg.aux_channels
        self.reg_channels = 4 * reg
        wide = max(16, channels[0] // 4, 4 * reg)  # YOLOv8's localization width, every level
        c3 = max(channels[0], min(nc, 100))
        self.loc, self.cls = nn.ModuleList(), nn.ModuleList()
        for c, s in zip(channels, cfg.strides, strict=True):
            c2 = max(16, c) if s == 4 and cfg.light_p2_head else wide
            self.loc.append(nn.Sequential(Conv(c, c2, 3), Conv(c2, c2, 3), nn.Conv2d(c2, 4 * reg + aux, 1)))
            self.cls.append(nn.Sequential(Conv(c, c3, 3), Conv(c3, c3, 3), nn.Conv2d(c3, nc, 1)))
            bias = self.loc[-1][-1].bias.data
            bias[:] = 0.0
            bias[:4 * reg] = 1.0
            if cfg.reliability_head:  # reliability starts low, like the classes
                bias[4 * reg] = math.log(5 / (640 / s) ** 2)
            self.cls[-1][-1].bias.data[:] = math.log(5 / nc / (640 / s) ** 2)  # prior: ~5 objects per 640 image

    def forward(self, feats: list[torch.Tensor]) -> list[torch.Tensor]:
        out = []
        for f, loc, cls in zip(feats, self.loc, self.cls, strict=True):
            box_aux = loc(f)
            out.append(torch.cat([box_aux[:, :self.reg_channels], cls(f), box_aux[:, self.reg_channels:]], 1))
        return out


class Detector(nn.Module):
    """forward(images) -> per-level maps (B, 4 * reg_max + num_classes + aux, H / s, W / s), or for
    the YOLOX heads (B, 4 + 1 + num_classes, H / s, W / s) (detector.yolo.yolox)."""

    WEIGHTS_FORMAT = "binpick-yolo-1"

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.backbone = Backbone(cfg)
        self.neck = Neck(cfg)
        self.enhancer = SmallObjectEnhancer(cfg, self.neck.out_channels) if cfg.soe is not None else None
        self.attention = ChannelSpatialAttention(self.neck.out_channels[0]) if cfg.csam else None
        self.head = (YOLOXHead(cfg.num_classes, self.neck.out_channels) if cfg.yolox_head
                     else DetectHead(cfg, self.neck.out_channels))

    def forward(self, images: torch.Tensor, small_prior: torch.Tensor | None = None) -> list[torch.Tensor]:
        """small_prior: the batch's share of small objects (S0 eq. 8, training only)."""
        check_images(images)
        return self.maps(images, small_prior)

    def maps(self, images: torch.Tensor, small_prior: torch.Tensor | None = None) -> list[torch.Tensor]:
        """forward() without the input checks (what the ONNX export traces)."""
        feats = self.neck(self.backbone(images))
        if self.enhancer is not None:
            feats = self.enhancer(feats, small_prior)
        if self.attention is not None:  # S3: on the highest-resolution neck output
            feats = [self.attention(feats[0]), *feats[1:]]
        return self.head(feats)


def check_images(images: torch.Tensor) -> None:
    """A clear error for anything but float (B, 3, H, W) with H and W multiples of 32."""
    if images.ndim != 4 or images.shape[1] != 3 or not images.is_floating_point():
        raise ConfigError(f"images must be float (B, 3, H, W), got {tuple(images.shape)} {images.dtype}")
    if images.shape[2] % 32 or images.shape[3] % 32:
        raise ConfigError(f"image height and width must be multiples of 32, got {tuple(images.shape[2:])}")


def anchor_points(maps: list[torch.Tensor], strides) -> tuple[torch.Tensor, torch.Tensor]:
    """Cell centres (A, 2) in px and their strides (A, 1) for the levels' maps."""
    cells, stride_list = grid_cells(maps, strides)
    return (cells + 0.5) * stride_list, stride_list


def flatten(maps: list[torch.Tensor], cfg: ModelConfig) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """Box distributions (B, A, 4, reg_max), class logits (B, A, num_classes) and, for S0,
    (B, A, cfg.aux_channels): the boundary-reliability logit, then the grasp correction (du, dv)
    in strides (None without either)."""
    b = maps[0].shape[0]
    x = torch.cat([m.reshape(b, m.shape[1], -1) for m in maps], 2).permute(0, 2, 1)
    sizes = (4 * cfg.reg_max, cfg.num_classes, cfg.aux_channels)
    box, cls, aux = x.split(sizes, 2)
    return box.reshape(b, -1, 4, cfg.reg_max), cls, aux if cfg.aux_channels else None


def decode_boxes(box_dist: torch.Tensor, points: torch.Tensor, strides: torch.Tensor) -> torch.Tensor:
    """DFL expectation -> (B, A, 4) boxes x0, y0, x1, y1 in px."""
    bins = torch.arange(box_dist.shape[-1], dtype=box_dist.dtype, device=box_dist.device)
    ltrb = (box_dist.softmax(-1) * bins).sum(-1) * strides
    return torch.cat([points - ltrb[..., :2], points + ltrb[..., 2:]], -1)


def predictions(maps: list[torch.Tensor], cfg: ModelConfig) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor,
                                                                     torch.Tensor | None]:
    """Decoded outputs of either head: boxes (B, A, 4) px, class scores (B, A, C) in [0, 1], the
    anchors' strides (A, 1) and S0's aux outputs (B, A, aux) or None."""
    if cfg.yolox_head:
        cells, strides = grid_cells(maps, cfg.strides)
        t, obj, cls = flatten_yolox(maps, cfg.num_classes)
        return decode_yolox(t, cells, strides, cfg.box_decode), torch.sigmoid(obj)[..., None] * cls.sigmoid(), \
            strides, None
    points, strides = anchor_points(maps, cfg.strides)
    dist, logits, aux = flatten(maps, cfg)
    return decode_boxes(dist, points, strides), logits.sigmoid(), strides, aux


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def split_aux(aux: torch.Tensor | None, cfg: ModelConfig) -> tuple[torch.Tensor | None, torch.Tensor | None]:
    """(B, A, aux) -> boundary-reliability logit (B, A) and grasp correction (B, A, 2) in strides,
    each None where the config has no such output."""
    if aux is None:
        return None, None
    k = int(cfg.reliability_head)
    return (aux[..., 0] if k else None), (aux[..., k:k + 2] if cfg.grasp_refinement else None)
