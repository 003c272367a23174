"""YOLOv8 detection loss: BCE on classes against task-aligned soft targets, CIoU and DFL on the
foreground boxes; gains box 7.5, cls 0.5, dfl 1.5, all normalised by the target-score sum.

S0's terms (eq. 12), each with its switch in SOEConfig: small objects weigh (1 + lambda_1)
in the box terms (L_small, with the scale-aware assignment), boundary reliability learns
the IoU of its box (L_bd, BCE, 0 on background), the grasp correction moves the box centre
onto the labelled grasp centre (L_grasp, L1 in stride units), and on pairs of consecutive
frames the prediction of frame t, moved by the image motion m_t, should be that of frame
t + 1 (L_cons, eq. 13): mean |h_t + m_t - h_{t+1}|_1 / size * exp(-kappa |m_t|), where h is
an object's box and grasp centre averaged over its assigned anchors (weights: the alignment
targets), size its box's longer side, and m_t the motion of its labelled grasp centre (in a
real cell the belt encoder or optical flow gives it).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import torch
import torch.nn.functional as F

from binpick.detector.yolo.assigner import TaskAlignedAssigner
from binpick.detector.yolo.boxes import ciou
from binpick.detector.yolo.config import ModelConfig
from binpick.detector.yolo.model import anchor_points, decode_boxes, flatten, split_aux


@dataclass(frozen=True)
class LossGains:
    """YOLOv8's gains; S0's lambda_1-4 are the model's (SOEConfig.lambda_small, _bd, _grasp, _cons)."""

    box: float = 7.5
    cls: float = 0.5
    dfl: float = 1.5


@dataclass(frozen=True)
class Targets:
    """Padded per image: labels (B, G) long, boxes (B, G, 4) px, valid (B, G) bool,
    centers (B, G, 2) grasp centres px, small (B, G) float (1 where rho < 0.01), instance
    (B, G) long part ids, pairs (P, 2) long: batch indices of frames t and t + 1."""

    labels: torch.Tensor
    boxes: torch.Tensor
    valid: torch.Tensor
    centers: torch.Tensor | None = None
    small: torch.Tensor | None = None
    instance: torch.Tensor | None = None
    pairs: torch.Tensor | None = None

    def to(self, device: torch.device | str) -> Targets:
        """These targets on `device` (the training network's)."""
        return replace(self, **{f.name: getattr(self, f.name).to(device) for f in fields(self)
                                if getattr(self, f.name) is not None})

    def small_prior(self) -> torch.Tensor:
        """The batch's share of small objects (S0 eq. 8's mean(z))."""
        if self.small is None or not self.valid.any():
            return torch.zeros((), device=self.labels.device)
        return self.small[self.valid].float().mean()


class DetectionLoss:
    def __init__(self, cfg: ModelConfig, gains: LossGains = LossGains(), assigner: TaskAlignedAssigner | None = None):
        self.cfg, self.gains = cfg, gains
        self.assigner = assigner or TaskAlignedAssigner()

    def __call__(self, maps: list[torch.Tensor], t: Targets) -> tuple[torch.Tensor, dict[str, float]]:
        """Returns the loss times the batch size (as YOLOv8 does) and its parts."""
        cfg, g, soe = self.cfg, self.gains, self.cfg.soe
        points, strides = anchor_points(maps, cfg.strides)
        box_dist, cls_logits, aux = flatten(maps, cfg)
        reliability, correction = split_aux(aux, cfg)
        pred_boxes = decode_boxes(box_dist, points, strides)
        small = t.small.float() if t.small is not None else torch.zeros_like(t.labels, dtype=torch.float32)
        scale_aware = soe is not None and soe.scale_aware_assign
        scale_boundary = (small, reliability.detach().sigmoid(), soe.mu, soe.nu) if scale_aware else None
        a = self.assigner(cls_logits.detach().sigmoid(), pred_boxes.detach(), points, t.labels, t.boxes, t.valid,
                          scale_boundary)
        norm = a.scores.sum().clamp(min=1.0)
        loss_cls = F.binary_cross_entropy_with_logits(cls_logits, a.scores, reduction="sum") / norm
        fg = a.foreground
        zero = box_dist.sum() * 0.0
        loss_box = loss_dfl = loss_bd = loss_grasp = loss_cons = zero
        centres = (pred_boxes[..., :2] + pred_boxes[..., 2:]) / 2
        if correction is not None:
            centres = centres.detach() + correction * strides  # the correction learns; the box keeps its own loss
        if fg.any():
            weight = a.scores.sum(-1)[fg]
            weight_box = weight * (1.0 + soe.lambda_small * small.gather(1, a.gt_index)[fg]) if scale_aware else weight
            overlap = ciou(pred_boxes[fg], a.boxes[fg])
            loss_box = ((1.0 - overlap) * weight_box).sum() / norm
            s = strides.expand(fg.shape[0], -1, -1)[fg]
            p = points.expand(fg.shape[0], -1, -1)[fg]
            tb = a.boxes[fg]
            ltrb = (torch.cat([p - tb[:, :2], tb[:, 2:] - p], -1) / s).clamp(0, cfg.reg_max - 1 - 0.01)
            lo = ltrb.floor().long()
            w_hi = (ltrb - lo).reshape(-1)
            logits = box_dist[fg].reshape(-1, cfg.reg_max)
            dfl = (F.cross_entropy(logits, lo.reshape(-1), reduction="none") * (1 - w_hi)
                   + F.cross_entropy(logits, (lo + 1).reshape(-1), reduction="none") * w_hi).reshape(-1, 4).mean(-1)
            loss_dfl = (dfl * weight_box).sum() / norm
            if reliability is not None:
                iou_target = torch.zeros_like(reliability)
                iou_target[fg] = overlap.detach().clamp(0, 1)
                loss_bd = F.binary_cross_entropy_with_logits(reliability, iou_target, reduction="sum") / norm
            if correction is not None:
                target_c = t.centers.gather(1, a.gt_index[..., None].expand(-1, -1, 2))[fg]
                loss_grasp = ((centres[fg] - target_c).abs().sum(-1) / s[:, 0] * weight).sum() / norm
            if soe is not None and soe.consistency and t.pairs is not None and len(t.pairs):
                loss_cons = self._consistency(torch.cat([pred_boxes, centres], -1), a, t, soe.kappa)
        total = g.box * loss_box + g.cls * loss_cls + g.dfl * loss_dfl
        if soe is not None:
            total = total + soe.lambda_bd * loss_bd + soe.lambda_grasp * loss_grasp + soe.lambda_cons * loss_cons
        parts = {"box": loss_box, "cls": loss_cls, "dfl": loss_dfl}
        if reliability is not None:
            parts["bd"] = loss_bd
        if correction is not None:
            parts["grasp"] = loss_grasp
        if soe is not None and soe.consistency:
            parts["cons"] = loss_cons
        return total * cls_logits.shape[0], {k: float(v.detach()) for k, v in parts.items()}

    @staticmethod
    def _consistency(h: torch.Tensor, a, t: Targets, kappa: float) -> torch.Tensor:
        """L_cons over the batch's frame pairs; h (B, A, 6): box and grasp centre per anchor, px."""
        B, G = t.labels.shape
        weights = a.scores.sum(-1) * a.foreground  # (B, A)
        objects = torch.arange(G, device=h.device)[None, :, None]
        member = (a.gt_index[:, None, :] == objects) * weights[:, None, :]  # (B, G, A)
        mass = member.sum(-1)
        h_obj = torch.einsum("bga,bad->bgd", member, h) / mass.clamp(min=1e-9)[..., None]  # (B, G, 6)
        seen = t.valid & (mass > 0)
        terms = []
        for i, j in t.pairs.tolist():
            same = (t.instance[i][:, None] == t.instance[j][None, :]) & seen[i][:, None] & seen[j][None, :]
            gi, gj = torch.nonzero(same, as_tuple=True)
            if len(gi) == 0:
                continue
            motion = t.centers[j, gj] - t.centers[i, gi]  # (M, 2) px, the true image motion
            moved = h_obj[i, gi] + motion.repeat(1, 3)
            box = t.boxes[j, gj]
            size = (box[:, 2:] - box[:, :2]).amax(-1).clamp(min=8.0)
            relax = torch.exp(-kappa * motion.norm(dim=-1))
            terms.append((moved - h_obj[j, gj]).abs().sum(-1) / size * relax)
        if not terms:
            return h.sum() * 0.0
        return torch.cat(terms).mean()
