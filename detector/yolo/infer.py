"""Inference: decode the head, keep confident boxes, class-wise non-maximum suppression."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from binpick.detector.yolo.model import Detector, predictions, split_aux
from binpick.sim.errors import ConfigError


@dataclass(frozen=True)
class Detections:
    """boxes (N, 4) px x0, y0, x1, y1; scores (N,); classes (N,) global class ids; best first; centers (N, 2)
    grasp centres px (the box centre, plus the learned correction of S0 eq. 11 where the model
    has one); reliability (N,) S0's boundary reliability (1 where the model has none)."""

    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    centers: np.ndarray
    reliability: np.ndarray


def nms(boxes: torch.Tensor, scores: torch.Tensor, iou: float) -> torch.Tensor:
    """Indices kept by greedy NMS, highest score first (torch's order of the scores; the overlaps in numpy, the
    same float32 arithmetic at a fraction of torch's per-call overhead)."""
    order = scores.argsort(descending=True).numpy()
    b = boxes.numpy()
    areas = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    keep = []
    while order.size:
        i = order[0]
        keep.append(int(i))
        if order.size == 1:
            break
        rest = order[1:]
        lt = np.maximum(b[i, :2], b[rest, :2])
        rb = np.minimum(b[i, 2:], b[rest, 2:])
        inter = (rb - lt).clip(min=0).prod(-1)
        overlap = inter / (areas[i] + areas[rest] - inter + 1e-9)
        order = rest[overlap <= iou]
    return torch.tensor(keep, dtype=torch.long)


def fitted(image: np.ndarray, input_size: tuple[int, int] | None) -> np.ndarray:
    """An (H, W, ...) image resized (area interpolation) to a model's input_size (W, H), or as it is where that is
    None or its size already: what a network with ModelConfig.input_size sees, in training and at inference."""
    if input_size is None or image.shape[1::-1] == tuple(input_size):
        return image
    return cv2.resize(image, tuple(input_size), interpolation=cv2.INTER_AREA)


def network_input(image_rgb: np.ndarray) -> torch.Tensor:
    """(1, 3, Hp, Wp) float in [0, 1]: an (H, W, 3) uint8 RGB image padded with zeros to multiples of 32, as
    the network takes it."""
    if image_rgb.ndim != 3 or image_rgb.shape[2] != 3 or image_rgb.dtype != np.uint8:
        raise ConfigError(f"image must be (H, W, 3) uint8, got {image_rgb.shape} {image_rgb.dtype}")
    H, W = image_rgb.shape[:2]
    x = np.zeros((1, 3, -(-H // 32) * 32, -(-W // 32) * 32), np.float32)  # numpy: a sixth of torch's time here
    x[0, :, :H, :W] = image_rgb.transpose(2, 0, 1)
    np.divide(x, np.float32(255.0), out=x)  # the same float32 quotients as torch's (all 256 levels compared)
    return torch.from_numpy(x)


def run_network(model, x: torch.Tensor) -> list[torch.Tensor]:
    """The network's maps of x, on the CPU: a torch model runs on its parameters' device (a network in training on
    a GPU), anything else (an ONNX Runtime session) as it is."""
    device = next(model.parameters()).device if isinstance(model, torch.nn.Module) else None
    if device is None or device.type == "cpu":
        return model(x)
    return [m.cpu() for m in model(x.to(device))]


@torch.no_grad()
def detect(model: Detector, image_rgb: np.ndarray, conf: float = 0.25, iou: float = 0.6,
           max_det: int = 300, min_reliability: float | None = None) -> Detections:
    """Detect on one (H, W, 3) uint8 RGB image (H, W padded up to multiples of 32), the network
    run by the torch model or anything called like it in eval mode (onnx_backend.OnnxDetector, its ONNX
    Runtime session).  min_reliability: S0's rejection of weak boundaries (default: the model config's 0.42).
    A model with an input_size sees the image resized to it; its boxes and centres come back in image px."""
    H, W = image_rgb.shape[:2]
    seen = fitted(image_rgb, model.cfg.input_size)
    x = network_input(seen)
    if getattr(model, "training", False):  # a network validated in training; eval() walks every module (~4 ms)
        model.eval()
    maps = run_network(model, x)
    boxes, class_scores, strides, aux = predictions(maps, model.cfg)
    boxes = boxes[0]
    scores, classes = class_scores[0].max(-1)
    keep = scores > conf
    reliability, correction = split_aux(aux, model.cfg)
    centers = (boxes[:, :2] + boxes[:, 2:]) / 2
    if correction is not None:  # S0 eq. 11: the grasp centre is the box centre plus a learned correction
        centers = centers + correction[0] * strides
    if reliability is not None:  # weak boundaries are rejected (S0)
        reliability = reliability[0].sigmoid()
        gate = model.cfg.soe.min_boundary_reliability if min_reliability is None else min_reliability
        keep &= reliability >= gate
    else:
        reliability = torch.ones_like(scores)
    extra = torch.cat([centers, reliability[:, None]], 1)[keep]
    boxes, scores, classes = boxes[keep], scores[keep], classes[keep]
    if seen is not image_rgb:  # back from the network's input to the image
        scale = torch.tensor([W / seen.shape[1], H / seen.shape[0]])
        boxes, extra[:, :2] = boxes * scale.repeat(2), extra[:, :2] * scale
    boxes[:, [0, 2]] = boxes[:, [0, 2]].clamp(0, W)
    boxes[:, [1, 3]] = boxes[:, [1, 3]].clamp(0, H)
    if len(scores) > 3000:
        top = scores.topk(3000).indices
        boxes, scores, classes = boxes[top], scores[top], classes[top]
        extra = extra[top]
    if len(scores) == 0:
        return Detections(np.zeros((0, 4), np.float32), np.zeros(0, np.float32), np.zeros(0, int),
                          np.zeros((0, 2), np.float32), np.zeros(0, np.float32))
    kept = nms(boxes + classes[:, None].float() * 4096.0, scores, iou)[:max_det]  # offset: NMS per class
    global_ids = np.asarray(model.cfg.class_ids, dtype=int)
    return Detections(boxes[kept].numpy(), scores[kept].numpy(), global_ids[classes[kept].numpy()],
                      extra[kept, :2].numpy(), extra[kept, 2].numpy())
