"""Task-aligned assignment (TOOD / YOLOv8): each ground-truth box takes the top-k anchors by
alignment t = s^alpha * IoU^beta among the anchors whose centres lie inside it; an anchor
claimed by several boxes keeps the one it overlaps most.  Defaults: top-k 10, alpha 0.5, beta 6."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from binpick.detector.yolo.boxes import box_iou_pairwise


@dataclass(frozen=True)
class Assignment:
    """Per image and anchor: target box (B, A, 4) px, class scores (B, A, C) soft targets,
    foreground mask (B, A) and the index of the assigned ground truth (B, A)."""

    boxes: torch.Tensor
    scores: torch.Tensor
    foreground: torch.Tensor
    gt_index: torch.Tensor


class TaskAlignedAssigner:
    def __init__(self, topk: int = 10, alpha: float = 0.5, beta: float = 6.0, eps: float = 1e-9) -> None:
        self.topk, self.alpha, self.beta, self.eps = topk, alpha, beta, eps

    @torch.no_grad()
    def __call__(self, pred_scores: torch.Tensor, pred_boxes: torch.Tensor, points: torch.Tensor,
                 gt_labels: torch.Tensor, gt_boxes: torch.Tensor, gt_valid: torch.Tensor,
                 scale_boundary: tuple[torch.Tensor, torch.Tensor, float, float] | None = None) -> Assignment:
        """pred_scores (B, A, C) sigmoid, pred_boxes (B, A, 4) px, points (A, 2) px,
        gt_labels (B, G) long, gt_boxes (B, G, 4) px, gt_valid (B, G) bool (padding False).
        scale_boundary: (z (B, G) small-object indicator, boundary reliability (B, A), mu, nu)
        turns the alignment into S0's eq. 10, t (1 + mu z_i)(1 + nu B_j)."""
        B, A, C = pred_scores.shape
        G = gt_boxes.shape[1]
        if G == 0:
            like = {"device": pred_scores.device}
            return Assignment(torch.zeros(B, A, 4, **like), torch.zeros(B, A, C, **like),
                              torch.zeros(B, A, dtype=torch.bool, **like), torch.zeros(B, A, dtype=torch.long, **like))
        x, y = points[:, 0], points[:, 1]
        inside = ((x[None, None] > gt_boxes[..., 0:1]) & (x[None, None] < gt_boxes[..., 2:3])
                  & (y[None, None] > gt_boxes[..., 1:2]) & (y[None, None] < gt_boxes[..., 3:4]))  # (B, G, A)
        inside &= gt_valid[..., None]
        iou = box_iou_pairwise(gt_boxes, pred_boxes).clamp(0)  # (B, G, A)
        labels = gt_labels.clamp(0, C - 1)
        score = pred_scores.gather(2, labels[:, None, :].expand(B, A, G)).permute(0, 2, 1)  # (B, G, A)
        align = score.pow(self.alpha) * iou.pow(self.beta) * inside
        if scale_boundary is not None:
            z, boundary, mu, nu = scale_boundary
            align = align * (1.0 + mu * z[..., None]) * (1.0 + nu * boundary[:, None, :])
        k = min(self.topk, A)
        top = (align + self.eps * inside).topk(k, dim=-1).indices  # inside anchors first, even at t = 0
        chosen = torch.zeros_like(inside)
        chosen.scatter_(-1, top, True)
        chosen &= inside
        # An anchor claimed twice keeps its highest-IoU box.
        multi = chosen.sum(1, keepdim=True) > 1
        best = iou.argmax(1, keepdim=True)
        one_hot = torch.zeros_like(chosen).scatter_(1, best, True)
        chosen = torch.where(multi, one_hot & chosen.any(1, keepdim=True), chosen)
        foreground = chosen.any(1)
        gt_index = chosen.float().argmax(1)
        boxes = gt_boxes.gather(1, gt_index[..., None].expand(B, A, 4))
        cls = labels.gather(1, gt_index)
        align = align * chosen
        norm = (align.amax(-1, keepdim=True) + self.eps)
        max_iou = (iou * chosen).amax(-1, keepdim=True)
        weight = (align / norm * max_iou).amax(1)  # (B, A)
        scores = torch.zeros(B, A, C, device=pred_scores.device)
        scores.scatter_(2, cls[..., None], 1.0)
        scores = scores * (weight * foreground)[..., None]
        return Assignment(boxes, scores, foreground, gt_index)
