"""A trained YOLO-family detector behind the Proposer interface.

The network gives boxes, classes and scores; the grasp inside each box comes from one of three
stages (`grasp`):
  "mask": read off the depth: the pixels standing above the support plane form the part's
      mask, whose centre, PCA axis and width give (u, v, angle, width) as for the classical
      proposer (S0, S3's PCA angle).
  "aspect": S1's: the box centre, the depth there repaired by fast marching (Telea) where the
      sensor lost it, the jaw across the pose angle that the box's aspect ratio gives (S1
      Table I), opened to the box's extent along the jaw.
  "suction": S2's: each box prompts a segmentation (depth above the box's border, refined by
      GrabCut: the stand-in for SAM); boxes above confidence 0.8 are picked largest mask first;
      the suction pose (surface normal at the point nearest the mask's centroid) is the lifting's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from binpick.detector.box_grasps import box_grasps
from binpick.detector.candidates import DETECTION_FLOOR, MAX_DETECTIONS, Detection, GraspCandidate
from binpick.detector.classical.aspect import aspect_ratio_angle
from binpick.detector.classical.box_segment import box_mask
from binpick.detector.classical.depth_repair import repair_depth
from binpick.detector.classical.suction import MIN_CONFIDENCE, pick_order
from binpick.detector.lifting import centre_depth
from binpick.detector.weights_file import WEIGHTS_DIR, load_weights
from binpick.detector.yolo.infer import Detections, detect
from binpick.detector.yolo.int8 import DEFAULT_TOLERANCE, calibration_from_datasets
from binpick.detector.yolo.onnx_backend import runner
from binpick.sim.errors import ConfigError, NoGraspError
from binpick.sim.observation import Observation

GRASP_STAGES = ("mask", "aspect", "suction")
TERMINAL_GRASPS = ("blob", "sleeve")  # where the mask stage grips a terminal


def recipe(train: dict) -> str:
    """How weights were trained, from their train_config: "30 epochs x 60 iters on bits900, seed 0"."""
    if not train:
        return "-"
    iters = f" x {train['iters']} iters" if train.get("iters") else ""
    data = train.get("data", ())
    seed = f", seed {train['seed']}" if "seed" in train else ""
    return f"{train['epochs']} epochs{iters}" + (f" on {', '.join(Path(d).name for d in data)}" if data else "") + seed


class YOLOProposer:
    """model: the network's name ("csam-yolov8-n"); name: the proposer's, where it differs ("csam-yolo").
    weights: a weights file (default: the shipped detector/weights/NAME.pt, NAME the proposer's).  backend: "torch",
    "onnx" (ONNX Runtime, the `onnx` extra) or "onnx-int8" (quantized, detector/yolo/int8.py: calibration names
    binpick datasets whose train split calibrates it, comma-separated; int8_tolerance: the largest share of
    its detections on training frames that may differ from FP32's, averaged over IoU 0.5-0.95:
    int8.tight_agreement).  conf, iou: score threshold and NMS IoU.
    min_reliability: S0's boundary-reliability gate (default: the model's, 0.42).
    grasp: the stage that turns a box into a grasp, "mask", "aspect" (S1) or "suction" (S2).
    min_confidence: the "suction" stage's pick threshold (S2: 0.8).
    terminals: where the "mask" stage grips a box the network calls a ring or fork terminal: "blob" (its blob's
    centre, as for every part) or "sleeve" (its crimp sleeve, the highest part of the blob, gripped as a part of its
    own: box_grasps.sleeve_mask; S0's learned centre does not apply to it)."""

    def __init__(self, *, model: str, name: str | None = None, weights: str | None = None, conf: float = 0.25,
                 iou: float = 0.6, backend: str = "torch", min_reliability: float | None = None,
                 grasp: str = "mask", min_confidence: float = MIN_CONFIDENCE, calibration: str | None = None,
                 int8_tolerance: float = DEFAULT_TOLERANCE, terminals: str = "blob") -> None:
        if grasp not in GRASP_STAGES:
            raise ConfigError(f"unknown grasp stage {grasp!r}; valid: {', '.join(GRASP_STAGES)}")
        if terminals not in TERMINAL_GRASPS:
            raise ConfigError(f"unknown terminals={terminals!r}; valid: {', '.join(TERMINAL_GRASPS)}")
        if terminals != "blob" and grasp != "mask":
            raise ConfigError(f"terminals={terminals} is for the mask grasp stage, not grasp={grasp}")
        self.terminals = terminals
        if not 0 <= conf < 1:
            raise ConfigError(f"conf must be in [0, 1), got {conf}")
        if not 0 < iou <= 1:
            raise ConfigError(f"iou must be in (0, 1], got {iou}")
        if not 0 <= min_confidence < 1:
            raise ConfigError(f"min_confidence must be in [0, 1), got {min_confidence}")
        self.grasp, self.min_confidence = grasp, min_confidence
        if min_reliability is not None and not 0 <= min_reliability < 1:
            raise ConfigError(f"min_reliability must be in [0, 1), got {min_reliability}")
        path = Path(str(weights)) if weights is not None else WEIGHTS_DIR / f"{name or model}.pt"
        self.net = load_weights(path)
        if self.net.cfg.name != model:
            raise ConfigError(f"{path} holds a {self.net.cfg.name} model, not {model}")
        if calibration is not None and backend != "onnx-int8":
            raise ConfigError("calibration is for backend=onnx-int8")
        frames = calibration_from_datasets(calibration, int8_tolerance) if backend == "onnx-int8" else None
        self.runner = runner(self.net, backend, frames)
        self.name, self.conf, self.iou, self.backend = name or model, conf, iou, backend
        self.min_reliability = min_reliability
        label = self.net.cfg.label if self.name == model else f"{self.name} ({self.net.cfg.label}, {grasp} stage)"
        size = self.net.cfg.input_size
        notes = [f"{size[0]}x{size[1]} input" if size else "",
                 f"gate {min_reliability:g}" if min_reliability is not None else "",
                 f"picks above {min_confidence:g}" if grasp == "suction" and min_confidence != MIN_CONFIDENCE else "",
                 "INT8" if backend == "onnx-int8" else "",
                 "terminals by the sleeve" if terminals == "sleeve" else ""]
        self.label = label + "".join(f" ({n})" for n in notes if n)
        self.recipe = recipe(self.net.weights_extra.get("train_config", {}))
        self.weights_sha256 = self.net.weights_sha256

    def reset(self, seed: int) -> None:
        pass

    def detect(self, frame: Observation) -> list[Detection]:
        """Every box the network scores above DETECTION_FLOOR (at most MAX_DETECTIONS), for mAP: no grasp
        stage, no operating threshold."""
        dets = detect(self.runner, frame.rgb, conf=DETECTION_FLOOR, iou=self.iou, max_det=MAX_DETECTIONS,
                      min_reliability=self.min_reliability)
        return [Detection(box=tuple(float(x) for x in box), score=float(score), class_id=int(cls))
                for box, score, cls in zip(dets.boxes, dets.scores, dets.classes, strict=True)]

    def propose(self, frame: Observation) -> list[GraspCandidate]:
        dets = detect(self.runner, frame.rgb, conf=self.conf, iou=self.iou, min_reliability=self.min_reliability)
        if len(dets.scores) == 0:
            return []
        if self.grasp == "aspect":
            return aspect_grasps(frame, dets)
        if self.grasp == "suction":
            return suction_grasps(frame, dets, self.min_confidence)
        centres = dets.centers if self.net.cfg.grasp_refinement else None  # S0 eq. 11: the learned centre
        return box_grasps(frame, dets.boxes, dets.scores, dets.classes, centres, dets.reliability,
                          sleeves=self.terminals == "sleeve")


def aspect_grasps(frame: Observation, dets: Detections) -> list[GraspCandidate]:
    """S1's stage on detections: the box centre, its depth (m) repaired by fast marching where the
    sensor lost it, the jaw across the part axis that S1 Table I reads off the box's aspect ratio
    (0-90 deg: the ratio cannot tell +30 deg from -30 deg), opened to the box's extent along the jaw."""
    out = []
    for box, score, cls in zip(dets.boxes, dets.scores, dets.classes, strict=True):
        x0, y0, x1, y1 = (float(b) for b in box)
        if x1 - x0 < 2 or y1 - y0 < 2:
            continue
        u, v = (x0 + x1) / 2, (y0 + y1) / 2
        try:
            depth = centre_depth(repair_depth(frame.depth, box), u, v)
        except NoGraspError:  # nothing in the box to repair from
            continue
        jaw = (aspect_ratio_angle(box) + np.pi / 2) % np.pi  # the table gives the part's axis
        extent = abs(np.cos(jaw)) * (x1 - x0) + abs(np.sin(jaw)) * (y1 - y0)
        out.append(GraspCandidate(u=u, v=v, angle=float(jaw), width_px=float(extent), score=float(score),
                                  class_id=int(cls), box=(x0, y0, x1, y1), depth_m=depth))
    return out


def suction_grasps(frame: Observation, dets: Detections,
                   min_confidence: float = MIN_CONFIDENCE) -> list[GraspCandidate]:
    """S2's stage on detections: a box-prompted mask per box (depth above the box border, GrabCut);
    boxes above min_confidence, largest mask first; each candidate carries its mask, from which the
    lifting takes the suction point and normal."""
    masks = []
    for box in dets.boxes:
        try:
            masks.append(box_mask(frame.rgb, frame.depth, box))
        except NoGraspError:  # a box without depth around it
            masks.append(np.zeros(frame.shape, bool))
    areas = [int(m.sum()) for m in masks]
    order = [i for i in pick_order(dets.scores, areas, min_confidence) if areas[i] >= 3]
    out = []
    for rank, i in enumerate(order):
        vv, uu = np.nonzero(masks[i])
        x0, y0, x1, y1 = (float(b) for b in dets.boxes[i])
        out.append(GraspCandidate(u=float(uu.mean()), v=float(vv.mean()), angle=0.0, width_px=1.0,
                                  score=1.0 - rank / len(order), confidence=float(dets.scores[i]),
                                  class_id=int(dets.classes[i]), box=(x0, y0, x1, y1), mask=masks[i]))
    return out
