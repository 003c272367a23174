"""A trained YOLO detector behind the Proposer interface.

The network gives boxes, classes and scores; the grasp inside each box is read off the
depth: the pixels standing above the support plane form the part's mask, whose centre,
PCA axis and width give (u, v, angle, width) as for the classical proposer.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from detector.candidates import GraspCandidate
from detector.classical_proposer import mask_grasp, support_heights
from detector.yolo.infer import detect
from detector.yolo.onnx_backend import runner
from detector.yolo.weights import WEIGHTS_DIR, load_weights
from sim.camera import Frame

MIN_PART_HEIGHT = 0.0007  # m above the support plane


class YOLOProposer:
    """weights: a weights file (default: the shipped one for `model`).  backend: "torch" or
    "onnx" (ONNX Runtime, the `onnx` extra).  conf, iou: score threshold and NMS IoU.
    min_reliability: S0's boundary-reliability gate (default: the model's, 0.42)."""

    def __init__(self, *, model: str, weights: str | None = None, conf: float = 0.25, iou: float = 0.6,
                 backend: str = "torch", min_reliability: float | None = None) -> None:
        if min_reliability is not None and not 0 <= min_reliability < 1:
            raise ValueError(f"min_reliability must be in [0, 1), got {min_reliability}")
        path = Path(weights) if weights else WEIGHTS_DIR / f"{model}.pt"
        self.net = load_weights(path)
        if self.net.cfg.name != model:
            raise ValueError(f"{path} holds a {self.net.cfg.name} model, not {model}")
        self.runner = runner(self.net, backend)
        self.name, self.conf, self.iou, self.backend = model, conf, iou, backend
        self.min_reliability = min_reliability
        self.label = self.net.cfg.label + (f" (gate {min_reliability:g})" if min_reliability is not None else "")
        train = self.net.weights_extra.get("train_config", {})
        self.recipe = (f"{train['epochs']} epochs" + (f" x {train['iters']} iters" if train.get("iters") else "")
                       if train else "-")

    def reset(self, scene) -> None:
        pass

    def propose(self, frame: Frame) -> list[GraspCandidate]:
        dets = detect(self.runner, frame.rgb, conf=self.conf, iou=self.iou, min_reliability=self.min_reliability)
        if len(dets.scores) == 0:
            return []
        height = support_heights(frame)
        fg = height > MIN_PART_HEIGHT
        out = []
        learned_centre = self.net.cfg.grasp_refinement
        for box, score, cls, centre, rel in zip(dets.boxes, dets.scores, dets.classes, dets.centers,
                                                dets.reliability, strict=True):
            x0, y0, x1, y1 = (int(round(b)) for b in box)
            inside = np.zeros_like(fg)
            inside[max(y0, 0):y1, max(x0, 0):x1] = fg[max(y0, 0):y1, max(x0, 0):x1]
            n, labels, stats, _ = cv2.connectedComponentsWithStats(inside.astype(np.uint8), connectivity=8)
            if n < 2:
                continue
            mask = labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
            if mask.sum() < 3:
                continue
            g = mask_grasp(frame, height, mask)
            u, v = (float(centre[0]), float(centre[1])) if learned_centre else (g.u, g.v)  # S0 eq. 11
            out.append(GraspCandidate(u=u, v=v, angle=g.angle, width_px=g.width_px,
                                      score=float(score) * (1.0 if g.clearance > -0.002 else 0.2),
                                      confidence=float(score), boundary_quality=float(rel),
                                      class_id=int(cls), box=(float(x0), float(y0), float(x1), float(y1))))
        return sorted(out, key=lambda c: -c.score)
