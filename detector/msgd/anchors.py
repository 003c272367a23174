"""Oriented square anchors in groups, cover boxes and the fully matching model of S4 (sec. 3).

A group: one grid point of one map and one of its two anchor sides; its n_angles anchors share
centre and side and point 180 / n_angles deg apart.  A grasp rectangle (x, y, w, h, theta) is
matched through its cover box, the square of side max(w, h) about its centre: the group's
matching score is the IoU of two axis-free squares (it depends on centres and sides only, S4
eq. 3).  A group is foreground when its best cover-box IoU exceeds t_b; its anchor nearest the
rectangle's angle is a positive grasp when that IoU exceeds t_g.

Rectangles are (..., 5): centre x, y px, w (along the jaw) and h px, theta rad in [0, pi).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from binpick.detector.msgd.config import MSGDConfig
from binpick.sim.errors import ConfigError


@dataclass(frozen=True)
class AnchorGroups:
    """centres (N, 2) px, sides (N,) px, level (N,) map index; groups ordered map by map, within a
    map row-major over the grid, the two sides innermost (the order of the network's outputs)."""

    centres: torch.Tensor
    sides: torch.Tensor
    level: torch.Tensor

    def to(self, device: torch.device | str) -> AnchorGroups:
        return AnchorGroups(self.centres.to(device), self.sides.to(device), self.level.to(device))


def anchor_groups(map_shapes: list[tuple[int, int]], image_shape: tuple[int, int], cfg: MSGDConfig) -> AnchorGroups:
    """Groups of maps (h_i, w_i) over an image (H, W): grid points at (j + 0.5) W / w_i."""
    if len(map_shapes) != len(cfg.anchor_sides):
        raise ConfigError(f"need {len(cfg.anchor_sides)} maps, got {len(map_shapes)}")
    H, W = image_shape
    centres, sides, level = [], [], []
    for k, ((h, w), pair) in enumerate(zip(map_shapes, cfg.anchor_sides, strict=True)):
        yy, xx = torch.meshgrid((torch.arange(h) + 0.5) * H / h, (torch.arange(w) + 0.5) * W / w, indexing="ij")
        c = torch.stack([xx, yy], -1).reshape(-1, 1, 2).expand(-1, 2, 2).reshape(-1, 2)
        centres.append(c)
        sides.append(torch.tensor(pair, dtype=torch.float32).repeat(h * w))
        level.append(torch.full((h * w * 2,), k))
    return AnchorGroups(torch.cat(centres).float(), torch.cat(sides), torch.cat(level))


def square_iou(c_a: torch.Tensor, l_a: torch.Tensor, c_b: torch.Tensor, l_b: torch.Tensor) -> torch.Tensor:
    """IoU of every square (centre c_a (N, 2), side l_a (N,)) with every square (c_b (G, 2), l_b (G,)): (N, G)."""
    lo = torch.maximum(c_a[:, None] - l_a[:, None, None] / 2, c_b[None] - l_b[None, :, None] / 2)
    hi = torch.minimum(c_a[:, None] + l_a[:, None, None] / 2, c_b[None] + l_b[None, :, None] / 2)
    inter = (hi - lo).clamp(min=0).prod(-1)
    return inter / (l_a[:, None] ** 2 + l_b[None] ** 2 - inter)


def cover_sides(rects: torch.Tensor) -> torch.Tensor:
    """Side of each rectangle's cover box: its longer side."""
    return rects[:, 2:4].amax(-1)


def angle_class(theta: torch.Tensor, cfg: MSGDConfig) -> torch.Tensor:
    """Index of the anchor angle j * 180 / n_angles nearest theta (rad)."""
    return torch.round(theta / cfg.unit_angle).long() % cfg.n_angles


def wrap_half_pi(d: torch.Tensor) -> torch.Tensor:
    """An undirected angle difference wrapped to [-pi/2, pi/2)."""
    return (d + np.pi / 2) % np.pi - np.pi / 2


@dataclass(frozen=True)
class Match:
    """Per group: foreground (N,) bool (best cover-box IoU > t_b); per anchor (N, n_angles): grasp
    labels 0/1 and the index of the anchor's rectangle (the best-overlapping rectangle of the
    anchor's angle class; a washer's rectangles at several angles make several anchors positive)."""

    foreground: torch.Tensor
    grasp: torch.Tensor
    rect_index: torch.Tensor


def match(groups: AnchorGroups, rects: torch.Tensor, cfg: MSGDConfig) -> Match:
    """The fully matching model on one image's rectangles (G, 5)."""
    N, A = len(groups.sides), cfg.n_angles
    like = {"device": groups.sides.device}
    if len(rects) == 0:
        return Match(torch.zeros(N, dtype=torch.bool, **like), torch.zeros(N, A, **like),
                     torch.zeros(N, A, dtype=torch.long, **like))
    iou = square_iou(groups.centres, groups.sides, rects[:, :2], cover_sides(rects))  # (N, G)
    classes = angle_class(rects[:, 4], cfg)
    grasp, index = torch.zeros(N, A, **like), torch.zeros(N, A, dtype=torch.long, **like)
    for j in range(A):
        best, idx = iou.masked_fill(classes[None] != j, -1.0).max(1)
        grasp[:, j] = (best > cfg.t_g).float()
        index[:, j] = idx
    return Match(iou.amax(1) > cfg.t_b, grasp, index)


SQRT2 = float(np.sqrt(2.0))


def oriented_square(centre, side: float, theta: float) -> np.ndarray:
    """(4, 2) corners of an oriented square anchor."""
    a = np.array([np.cos(theta), np.sin(theta)]) * side / 2
    b = np.array([-np.sin(theta), np.cos(theta)]) * side / 2
    c = np.asarray(centre, dtype=float)
    return np.array([c - a - b, c + a - b, c + a + b, c - a + b])


def matching_table(rects: np.ndarray, image_shape: tuple[int, int], map_shapes: list[tuple[int, int]],
                   cfg: MSGDConfig) -> dict:
    """S4 Table 1: for every rectangle (N, 5), the best IoU over the anchors, as oriented rectangles
    (exact polygon IoU with the nearest-angle anchor of every group that can touch it) and
    through cover boxes; the mean and how many exceed 0.7, 0.5 and 0.3."""
    from binpick.detector.dataset import rectangle_corners
    from binpick.detector.evaluation import rect_iou

    groups = anchor_groups(map_shapes, image_shape, cfg)
    rows = {"original": [], "cover box": []}
    r = torch.as_tensor(np.asarray(rects, dtype=np.float32)).reshape(-1, 5)
    square = square_iou(groups.centres, groups.sides, r[:, :2], cover_sides(r))
    for k, rect in enumerate(r.numpy()):
        reach = (groups.sides * SQRT2 + float(np.hypot(rect[2], rect[3]))) / 2  # any overlap at all
        near = torch.nonzero((groups.centres - torch.from_numpy(rect[:2])).norm(dim=-1) < reach).flatten()
        corners = rectangle_corners(rect[:2], float(rect[4]), float(rect[2]), float(rect[3]))
        theta_a = float(angle_class(torch.tensor(float(rect[4])), cfg)) * cfg.unit_angle
        # IoU <= I / (A + B - I), I the overlap of the two shapes' axis-aligned boxes (capped by both areas)
        area, sides = float(rect[2] * rect[3]), groups.sides[near]
        half = sides[:, None] / 2 * (abs(np.cos(theta_a)) + abs(np.sin(theta_a)))
        lo = torch.maximum(groups.centres[near] - half, torch.from_numpy(corners.min(0)).float())
        hi = torch.minimum(groups.centres[near] + half, torch.from_numpy(corners.max(0)).float())
        inter = torch.minimum((hi - lo).clamp(min=0).prod(-1), torch.minimum(sides**2, torch.tensor(area)))
        bound = inter / (sides**2 + area - inter)
        best = 0.0
        for j in torch.argsort(bound, descending=True).tolist():
            if float(bound[j]) <= best:
                break
            i = int(near[j])
            best = max(best, rect_iou(corners, oriented_square(groups.centres[i].numpy(), float(groups.sides[i]),
                                                               theta_a)))
        rows["original"].append(best)
        rows["cover box"].append(float(square[:, k].max()))
    return {name: {"mean_iou": float(np.mean(v)) if v else float("nan"),
                   **{f">{t}": int(np.sum(np.asarray(v) > t)) for t in (0.7, 0.5, 0.3)}, "total": len(v)}
            for name, v in rows.items()}
