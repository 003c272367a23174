"""Inference: every anchor's score (background x grasp probability; the grasp probability alone
without the background classifier), the best rectangles decoded, near-duplicates suppressed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from binpick.detector.msgd.anchors import anchor_groups
from binpick.detector.msgd.data import network_input
from binpick.detector.msgd.loss import decode
from binpick.detector.msgd.model import MSGD, flatten
from binpick.detector.yolo.infer import run_network
from binpick.sim.errors import ConfigError


@dataclass(frozen=True)
class Rectangles:
    """rects (M, 5) x, y, w, h px, theta rad; scores (M,); best first."""

    rects: np.ndarray
    scores: np.ndarray


@torch.no_grad()
def predict(model: MSGD, rgb: np.ndarray, depth: np.ndarray | None, top: int = 10,
            min_distance_px: float = 8.0) -> Rectangles:
    """Grasp rectangles on one (H, W, 3) uint8 frame (depth (H, W) m for RGB-D models), the image
    padded to multiples of 32; of rectangles whose centres lie within min_distance_px and whose
    angles within one anchor step, the better is kept."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ConfigError(f"image must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    cfg = model.cfg
    if cfg.rgbd and (depth is None or depth.shape != rgb.shape[:2]):
        raise ConfigError("an RGB-D model needs the frame's (H, W) depth")
    H, W = rgb.shape[:2]
    Hp, Wp = -(-H // 32) * 32, -(-W // 32) * 32
    x = np.zeros((4 if cfg.rgbd else 3, Hp, Wp), np.float32)
    x[:, :H, :W] = network_input(rgb, depth if cfg.rgbd else None)
    if model.training:  # a network validated in training (eval() walks every module)
        model.eval()
    maps = run_network(model, torch.from_numpy(x)[None])  # on the CPU, from a network in training on a GPU too
    groups = anchor_groups([m.shape[2:] for m in maps], (Hp, Wp), cfg)
    bg, grasp, reg = flatten(maps, cfg)
    scores = grasp[0].sigmoid()
    if cfg.background:
        scores = scores * bg[0].sigmoid()[:, None]
    flat = scores.reshape(-1)
    best = flat.topk(min(len(flat), 50 * top)).indices
    gi, aj = best // cfg.n_angles, best % cfg.n_angles
    theta_a = aj.float() * cfg.unit_angle
    rects = decode(reg[0, gi, aj], groups.centres[gi], groups.sides[gi], theta_a, cfg).numpy()
    s = flat[best].numpy()
    keep: list[int] = []
    for k in range(len(rects)):
        if len(keep) >= top:
            break
        close = [np.hypot(*(rects[k, :2] - rects[j, :2])) < min_distance_px
                 and min(abs(rects[k, 4] - rects[j, 4]), np.pi - abs(rects[k, 4] - rects[j, 4])) < cfg.unit_angle
                 for j in keep]
        if not any(close):
            keep.append(k)
    return Rectangles(rects[keep].astype(np.float32), s[keep].astype(np.float32))
