"""S4's loss (eqs. 2, 4-7): focal background classifier over all groups, focal grasp classifier
over the anchors of foreground groups (every anchor without the background classifier), CIoU on
(t_x, t_y, t_w, t_h) and Smooth-L1 on t_theta over the positive grasps; each term divided by
its count of positives.  L = L_grasp + lambda_bg L_background + lambda_box L_box.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from binpick.detector.msgd.anchors import AnchorGroups, match, wrap_half_pi
from binpick.detector.msgd.config import MSGDConfig
from binpick.detector.msgd.model import flatten
from binpick.detector.yolo.boxes import ciou


def encode(rects: torch.Tensor, centres: torch.Tensor, sides: torch.Tensor, theta_a: torch.Tensor,
           cfg: MSGDConfig) -> torch.Tensor:
    """Eq. 2: rectangles (M, 5) against anchors (centres (M, 2), sides (M,), angles (M,)) -> (M, 5)."""
    t_xy = (rects[:, :2] - centres) / sides[:, None]
    t_wh = torch.log(rects[:, 2:4].clamp(min=1e-3) / sides[:, None])
    t_theta = torch.atan(wrap_half_pi(rects[:, 4] - theta_a) / cfg.unit_angle) / cfg.beta
    return torch.cat([t_xy, t_wh, t_theta[:, None]], 1)


def decode(t: torch.Tensor, centres: torch.Tensor, sides: torch.Tensor, theta_a: torch.Tensor,
           cfg: MSGDConfig) -> torch.Tensor:
    """The inverse of encode: (M, 5) offsets -> rectangles (M, 5), theta in [0, pi)."""
    xy = centres + t[:, :2] * sides[:, None]
    wh = sides[:, None] * torch.exp(t[:, 2:4].clamp(-6, 6))
    arg = (cfg.beta * t[:, 4]).clamp(-1.5, 1.5)
    theta = (theta_a + cfg.unit_angle * torch.tan(arg)) % torch.pi
    return torch.cat([xy, wh, theta[:, None]], 1)


def focal(logits: torch.Tensor, target: torch.Tensor, gamma: float) -> torch.Tensor:
    """Eqs. 4-5, summed: -|p - y|^gamma log(1 - |p - y|), p = sigmoid(logits)."""
    p = torch.sigmoid(logits)
    return ((p - target).abs().pow(gamma) * F.binary_cross_entropy_with_logits(logits, target, reduction="none")).sum()


def _xywh_to_xyxy(b: torch.Tensor) -> torch.Tensor:
    return torch.cat([b[:, :2] - b[:, 2:] / 2, b[:, :2] + b[:, 2:] / 2], 1)


class MSGDLoss:
    def __init__(self, cfg: MSGDConfig) -> None:
        self.cfg = cfg

    def __call__(self, maps: list[torch.Tensor], groups: AnchorGroups,
                 rects: list[torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """maps: the network's output on a batch; rects: per image (G_i, 5) px."""
        cfg = self.cfg
        bg_logits, grasp_logits, reg = flatten(maps, cfg)
        A = cfg.n_angles
        theta_a = torch.arange(A, dtype=torch.float32, device=bg_logits.device) * cfg.unit_angle
        l_bg = l_grasp = l_box = bg_logits.sum() * 0.0
        n_fg = n_pos = 0
        for b, r in enumerate(rects):
            m = match(groups, r, cfg)
            n_fg += int(m.foreground.sum())
            if cfg.background:
                l_bg = l_bg + focal(bg_logits[b], m.foreground.float(), cfg.gamma)
                l_grasp = l_grasp + focal(grasp_logits[b][m.foreground], m.grasp[m.foreground], cfg.gamma)
            else:
                l_grasp = l_grasp + focal(grasp_logits[b], m.grasp, cfg.gamma)
            gi, aj = torch.nonzero(m.grasp > 0, as_tuple=True)
            n_pos += len(gi)
            if len(gi):
                target = encode(r[m.rect_index[gi, aj]], groups.centres[gi], groups.sides[gi], theta_a[aj], cfg)
                pred = reg[b, gi, aj]
                # CIoU in anchor units: boxes (t_x, t_y, e^t_w, e^t_h) against the target's.
                p_box = torch.cat([pred[:, :2], torch.exp(pred[:, 2:4].clamp(-6, 6))], 1)
                t_box = torch.cat([target[:, :2], torch.exp(target[:, 2:4])], 1)
                l_box = l_box + (1 - ciou(_xywh_to_xyxy(p_box), _xywh_to_xyxy(t_box))).sum() \
                    + F.smooth_l1_loss(pred[:, 4], target[:, 4], reduction="sum")
        l_bg, l_grasp, l_box = l_bg / max(n_fg, 1), l_grasp / max(n_fg if cfg.background else n_pos, 1), \
            l_box / max(n_pos, 1)
        total = l_grasp + cfg.lambda_bg * l_bg + cfg.lambda_box * l_box
        parts = {"grasp": l_grasp, "box": l_box}
        if cfg.background:
            parts["background"] = l_bg
        return total, {k: float(v.detach()) for k, v in parts.items()}
