"""S1's detector: a YOLOX-style decoupled head on the YOLOv8 backbone and PAN neck (P3-P5).

Per level: a 1x1 stem, then a class branch (two 3x3 convs, num_classes logits) and a
regression branch (two 3x3 convs, 4 box values t_x, t_y, t_w, t_h and 1 objectness logit).
Output per level: (B, 4 + 1 + num_classes, H / s, W / s).

Box decodes, cell (C_x, C_y) in grid units, prior p = the level's stride s, px:
  plain (YOLOX):     b_x = (t_x + C_x) s,           b_w = p exp(t_w)
  shrink (S1 1-4):   b_x = (sigmoid(t_x) + C_x) s,  b_w = p exp(-t_w)
Scores: sigmoid(objectness) * sigmoid(class logit).

Loss (YOLOX's terms; the assignment is the task-aligned one of the YOLOv8 models, top-k 10,
in place of SimOTA): 5 (1 - CIoU) on the assigned boxes, BCE objectness (1 on the assigned
anchors, 0 elsewhere), BCE classes on the assigned anchors against one-hot x IoU, each
normalised by the number of assigned anchors.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from binpick.detector.yolo.assigner import TaskAlignedAssigner
from binpick.detector.yolo.boxes import ciou
from binpick.detector.yolo.layers import Conv
from binpick.sim.errors import ConfigError

BOX_DECODES = ("plain", "shrink")


class YOLOXHead(nn.Module):
    def __init__(self, num_classes: int, channels: list[int]) -> None:
        super().__init__()
        hidden = channels[0]
        self.stems, self.cls, self.reg, self.cls_out, self.reg_out, self.obj_out = (nn.ModuleList() for _ in range(6))
        for c in channels:
            self.stems.append(Conv(c, hidden, 1))
            self.cls.append(nn.Sequential(Conv(hidden, hidden, 3), Conv(hidden, hidden, 3)))
            self.reg.append(nn.Sequential(Conv(hidden, hidden, 3), Conv(hidden, hidden, 3)))
            self.cls_out.append(nn.Conv2d(hidden, num_classes, 1))
            self.reg_out.append(nn.Conv2d(hidden, 4, 1))
            self.obj_out.append(nn.Conv2d(hidden, 1, 1))
            prior = math.log(0.01 / 0.99)  # YOLOX's prior probability 0.01
            self.cls_out[-1].bias.data[:] = prior
            self.obj_out[-1].bias.data[:] = prior

    def forward(self, feats: list[torch.Tensor]) -> list[torch.Tensor]:
        out = []
        for k, f in enumerate(feats):
            x = self.stems[k](f)
            r = self.reg[k](x)
            out.append(torch.cat([self.reg_out[k](r), self.obj_out[k](r), self.cls_out[k](self.cls[k](x))], 1))
        return out


def grid_cells(maps: list[torch.Tensor], strides) -> tuple[torch.Tensor, torch.Tensor]:
    """Cell indices (A, 2) (C_x, C_y, grid units) and their strides (A, 1) over the levels."""
    cells, stride_list = [], []
    for m, s in zip(maps, strides, strict=True):
        h, w = m.shape[2:]
        yy, xx = torch.meshgrid(torch.arange(h, dtype=torch.float32, device=m.device),
                                torch.arange(w, dtype=torch.float32, device=m.device), indexing="ij")
        cells.append(torch.stack([xx, yy], -1).reshape(-1, 2))
        stride_list.append(torch.full((h * w, 1), float(s), device=m.device))
    return torch.cat(cells), torch.cat(stride_list)


def flatten_yolox(maps: list[torch.Tensor], num_classes: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(B, A, 4) box values, (B, A) objectness logits, (B, A, num_classes) class logits."""
    b = maps[0].shape[0]
    x = torch.cat([m.reshape(b, m.shape[1], -1) for m in maps], 2).permute(0, 2, 1)
    box, obj, cls = x.split((4, 1, num_classes), 2)
    return box, obj[..., 0], cls


def decode_yolox(t: torch.Tensor, cells: torch.Tensor, strides: torch.Tensor, box_decode: str) -> torch.Tensor:
    """(B, A, 4) t_x, t_y, t_w, t_h -> (B, A, 4) boxes x0, y0, x1, y1 px by the chosen decode."""
    if box_decode not in BOX_DECODES:
        raise ConfigError(f"unknown box decode {box_decode!r}; valid: {', '.join(BOX_DECODES)}")
    if box_decode == "shrink":  # S1 eqs. 1-4: the centre stays in its cell, the size is p e^{-t}
        centre = (torch.sigmoid(t[..., :2]) + cells) * strides
        size = strides * torch.exp(-t[..., 2:].clamp(-10, 10))
    else:  # YOLOX
        centre = (t[..., :2] + cells) * strides
        size = strides * torch.exp(t[..., 2:].clamp(-10, 10))
    return torch.cat([centre - size / 2, centre + size / 2], -1)


class YOLOXLoss:
    def __init__(self, num_classes: int, strides: tuple[int, ...], box_decode: str, box_gain: float = 5.0,
                 assigner: TaskAlignedAssigner | None = None) -> None:
        self.num_classes, self.strides, self.box_decode, self.box_gain = num_classes, strides, box_decode, box_gain
        self.assigner = assigner or TaskAlignedAssigner()

    def __call__(self, maps: list[torch.Tensor], targets) -> tuple[torch.Tensor, dict[str, float]]:
        """Returns the loss times the batch size and its parts (box, obj, cls)."""
        cells, strides = grid_cells(maps, self.strides)
        t, obj, cls = flatten_yolox(maps, self.num_classes)
        boxes = decode_yolox(t, cells, strides, self.box_decode)
        scores = (torch.sigmoid(obj)[..., None] * torch.sigmoid(cls)).detach()
        a = self.assigner(scores, boxes.detach(), (cells + 0.5) * strides, targets.labels, targets.boxes,
                          targets.valid)
        fg = a.foreground
        n_fg = fg.sum().clamp(min=1).float()
        loss_obj = F.binary_cross_entropy_with_logits(obj, fg.float(), reduction="sum") / n_fg
        loss_box = loss_cls = boxes.sum() * 0.0
        if fg.any():
            overlap = ciou(boxes[fg], a.boxes[fg])
            loss_box = (1.0 - overlap).sum() / n_fg
            one_hot = F.one_hot(targets.labels.gather(1, a.gt_index)[fg], self.num_classes).float()
            target = one_hot * overlap.detach().clamp(0, 1)[:, None]
            loss_cls = F.binary_cross_entropy_with_logits(cls[fg], target, reduction="sum") / n_fg
        total = self.box_gain * loss_box + loss_obj + loss_cls
        parts = {"box": loss_box, "obj": loss_obj, "cls": loss_cls}
        return total * maps[0].shape[0], {k: float(v.detach()) for k, v in parts.items()}
