"""An Ultralytics YOLO model as a binpick proposer: the model's boxes, binpick's depth grasp stage.

The model is one trained by Ultralytics on binpick's own YOLO export (`binpick datagen` writes
yolo/data.yaml, whose class ids are binpick's global class ids), so a box's class is binpick's class."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from binpick.detector.box_grasps import box_grasps
from binpick.detector.candidates import DETECTION_FLOOR, MAX_DETECTIONS, Detection, GraspCandidate
from binpick.sim.errors import ConfigError
from binpick.sim.observation import Observation


class UltralyticsProposer:
    """weights: the trained model, a local .pt file (e.g. runs/detect/train/weights/best.pt).  conf, iou: the
    operating threshold and NMS overlap.  imgsz: the inference size, px (as trained)."""

    name = "ultralytics-yolo"
    tools = ("fingers",)

    def __init__(self, weights: str, conf: float = 0.25, iou: float = 0.6, imgsz: int = 640) -> None:
        if not Path(weights).is_file():
            raise ConfigError(f"ultralytics-yolo: weights {weights} is not a file (train one: see "
                              "examples/ultralytics_proposer/README.md)")
        # With a CUDA build of torch, torchvision.ops loads triton and its LLVM: loaded later, after the EGL
        # renderer's Mesa LLVM, it crashes the process.  Ultralytics is imported when built, so that
        # `binpick proposers` lists the plugin without it.
        import torchvision.ops  # noqa: F401
        from ultralytics import YOLO

        self.model = YOLO(str(weights), task="detect")
        self.conf, self.iou, self.imgsz = conf, iou, imgsz
        self.label = f"ultralytics {Path(weights).parent.parent.name}"

    def _boxes(self, observation: Observation, conf: float, max_det: int = 300):
        # Ultralytics takes a numpy image as BGR.
        result = self.model.predict(np.ascontiguousarray(observation.rgb[..., ::-1]), conf=conf, iou=self.iou,
                                    imgsz=self.imgsz, max_det=max_det, device="cpu", verbose=False)[0]
        b = result.boxes
        return b.xyxy.cpu().numpy(), b.conf.cpu().numpy(), b.cls.cpu().numpy().astype(int)

    def detect(self, observation: Observation) -> list[Detection]:
        """Every box above binpick's detection floor, for mAP in `binpick eval`."""
        boxes, scores, classes = self._boxes(observation, DETECTION_FLOOR, MAX_DETECTIONS)
        return [Detection(box=tuple(float(x) for x in box), score=float(s), class_id=int(c))
                for box, s, c in zip(boxes, scores, classes, strict=True)]

    def propose(self, observation: Observation) -> list[GraspCandidate]:
        boxes, scores, classes = self._boxes(observation, self.conf)
        return box_grasps(observation, boxes, scores, classes)
