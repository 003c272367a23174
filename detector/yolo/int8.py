"""INT8 detectors: ONNX Runtime's static quantization of the exported network (QDQ, weights per channel as
int8, activations as uint8, grouped convolutions and the first convolution left FP32), calibrated on training
frames, and refused where it strays from FP32.

Calibration takes the RGB frames of the `train` split of binpick datasets (`binpick datagen`), never test
frames: the activation ranges are fitted to CALIBRATION_FRAMES of them, and the quantized network is then
compared with the FP32 one on CHECK_FRAMES more.  Where its detections there (at the default threshold)
agree with FP32's less than 1 - `tolerance`, the quantized model is refused with one line: never a silently
worse detector.  Agreement is matched pairs over all boxes (boxes of one class paired by IoU 0.5 or more),
averaged over the IoU thresholds 0.50, 0.55, ..., 0.95 that a pair must reach to count, as COCO's mAP50-95
averages them: a network whose boxes all still overlap FP32's by 0.5 but have lost their tightness is refused
too (MATCH_IOUS).  The quantized model is cached (files.cache_dir("int8")), keyed by the exported FP32 model,
the calibration frames, the input shape, the ONNX Runtime version and RECIPE.  Needs the `onnx` extra.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from binpick.sim import files
from binpick.sim.errors import ConfigError, FileFormatError

CALIBRATION_FRAMES = 32
CHECK_FRAMES = 8
DEFAULT_TOLERANCE = 0.05  # at most this share of the detections may differ from FP32's
MATCH_IOU = 0.5  # boxes pair from this overlap up
MATCH_IOUS = (0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95)  # a pair counts at each one it reaches
RECIPE = "qdq-u8s8-per-channel-fp32-grouped-and-input-conv"  # how the model is quantized (part of the cache key)


@dataclass(frozen=True)
class Calibration:
    """frames: (N, H, W, 3) uint8 RGB training frames (the first CALIBRATION_FRAMES calibrate, the next
    CHECK_FRAMES check; with fewer, the calibration frames check too).  tolerance: the largest share of
    detections that may differ from FP32's (inf: no check, as for latency benches of untrained networks).
    source: where the frames came from (for messages)."""

    frames: tuple[np.ndarray, ...]
    tolerance: float = DEFAULT_TOLERANCE
    source: str = "frames"

    def __post_init__(self) -> None:
        if not self.frames:
            raise ConfigError("backend=onnx-int8: no calibration frames")
        if not self.tolerance > 0:
            raise ConfigError(f"int8_tolerance must be > 0, got {self.tolerance}")

    def digest(self) -> str:
        h = hashlib.sha256()
        for f in self.frames:
            h.update(np.ascontiguousarray(f).tobytes())
        return h.hexdigest()


def calibration_from_datasets(dirs: str | None, tolerance: float = DEFAULT_TOLERANCE) -> Calibration:
    """The training frames of binpick datasets (comma-separated folders), taken in turn from each, at most
    CALIBRATION_FRAMES + CHECK_FRAMES in all."""
    from binpick.detector.dataset import read_image, split_ids

    roots = [Path(d) for d in str(dirs or "").split(",") if d]
    if not roots:
        raise ConfigError("backend=onnx-int8 needs calibration=DATASET[,DATASET...]: the train split of binpick "
                          "datasets (binpick datagen --splits 1:0:0)")
    ids = []
    for root in roots:
        try:
            ids.append([(root, fid) for fid in split_ids(root, "train")])
        except FileFormatError as e:
            raise ConfigError(f"calibration={root}: {e}; calibrate on training frames (binpick datagen --splits "
                              "1:0:0), never on test frames") from None
    if not any(ids):
        raise ConfigError(f"calibration={dirs}: no training frames; make some with binpick datagen --splits 1:0:0")
    picked, wanted = [], CALIBRATION_FRAMES + CHECK_FRAMES
    while len(picked) < wanted and any(ids):
        for queue in ids:
            if queue and len(picked) < wanted:
                picked.append(queue.pop(0))
    frames = tuple(read_image(root, "rgb", fid, cv2.IMREAD_COLOR)[..., ::-1].copy() for root, fid in picked)
    return Calibration(frames=frames, tolerance=tolerance, source=str(dirs))


def _fitted(frame: np.ndarray, shape: tuple[int, int, int, int]) -> np.ndarray:
    """A frame resized (where its size differs) to the network input's H x W of `shape`."""
    _, _, H, W = shape
    return frame if frame.shape[:2] == (H, W) else cv2.resize(frame, (W, H), interpolation=cv2.INTER_AREA)


def _input(frame: np.ndarray, shape: tuple[int, int, int, int]) -> np.ndarray:
    """A frame as the network's input of `shape`, float in [0, 1] (infer.network_input of it fitted)."""
    from binpick.detector.yolo.infer import network_input

    return network_input(_fitted(frame, shape)).numpy()


def quantized_model(fp32: bytes, shape: tuple[int, int, int, int], calibration: Calibration, session,
                    cfg) -> bytes:
    """The INT8 model of the FP32 ONNX bytes for input `shape`, from the cache or quantized now and checked.
    session(model_bytes) -> an ONNX Runtime InferenceSession; cfg: the network's ModelConfig (decoding)."""
    import onnxruntime

    key = hashlib.sha256(b"".join([fp32, repr(shape).encode(), calibration.digest().encode(),
                                   onnxruntime.__version__.encode(), RECIPE.encode()])).hexdigest()[:32]
    path = files.cache_dir("int8") / f"{key}.onnx"
    if path.is_file():
        model = path.read_bytes()
    else:
        model = _quantize(fp32, shape, calibration)
        path.parent.mkdir(parents=True, exist_ok=True)
        files.write_bytes_atomic(path, model)
    _check(fp32, model, shape, calibration, session, cfg)
    return model


def _quantize(fp32: bytes, shape: tuple[int, int, int, int], calibration: Calibration, first_fp32: bool = True,
              reduce_range: bool = False) -> bytes:
    """The model quantized by RECIPE (the defaults); first_fp32=False quantizes the first convolution too, and
    reduce_range gives weights 7 bits (as docs/results/int8/agreement.py compares)."""
    try:
        import onnx
        from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
        from onnxruntime.quantization.shape_inference import quant_pre_process
    except ImportError:
        raise ConfigError("backend=onnx-int8 needs ONNX Runtime and onnx: pip install -e '.[onnx]'") from None
    frames = calibration.frames[:CALIBRATION_FRAMES]

    class Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self.frames = iter(frames)

        def get_next(self):
            frame = next(self.frames, None)
            return None if frame is None else {"images": _input(frame, shape)}

    with tempfile.TemporaryDirectory(prefix="binpick-int8-") as tmp:
        src, prepared, out = (os.path.join(tmp, n) for n in ("fp32.onnx", "prepared.onnx", "int8.onnx"))
        Path(src).write_bytes(fp32)
        quant_pre_process(src, prepared)
        graph = onnx.load(prepared).graph
        first = _input_convolutions(graph) if first_fp32 else []
        quantize_static(prepared, out, Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
                        reduce_range=reduce_range, activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                        nodes_to_exclude=_grouped_convolutions(graph) + first)
        return Path(out).read_bytes()


class _SessionNet:
    """An ONNX Runtime session called like a Detector (for infer.detect)."""

    def __init__(self, session, cfg) -> None:
        self.session, self.cfg = session, cfg

    def eval(self) -> _SessionNet:
        return self

    def __call__(self, images):
        import torch

        return [torch.from_numpy(o) for o in self.session.run(None, {"images": images.numpy()})]


def pair_overlaps(a, b, iou: float = MATCH_IOU) -> list[float]:
    """The IoU of each pair of detections (infer.Detections) of the same class, a's best score first, each paired
    with the free box of b it overlaps most, by `iou` or more."""
    from binpick.detector.evaluation import box_iou

    used, overlaps = set(), []
    for i in np.argsort(-a.scores, kind="stable"):
        best, best_iou = None, iou
        for j in range(len(b.scores)):
            if j not in used and b.classes[j] == a.classes[i]:
                overlap = box_iou(a.boxes[i], b.boxes[j])
                if overlap >= best_iou:
                    best, best_iou = j, overlap
        if best is not None:
            used.add(best)
            overlaps.append(float(best_iou))
    return overlaps


def agreement(a, b, iou: float = MATCH_IOU) -> tuple[int, int, int]:
    """(matched, boxes of a, boxes of b): pair_overlaps' pairs."""
    return len(pair_overlaps(a, b, iou)), len(a.scores), len(b.scores)


def frame_overlaps(exact, quantized, frames) -> tuple[list[float], int]:
    """pair_overlaps of two networks' detections (at the default threshold) over `frames` (RGB, at the networks'
    input size), and how many boxes both found there: tight_agreement's two arguments."""
    from binpick.detector.yolo.infer import detect

    overlaps, boxes = [], 0
    for frame in frames:
        a, b = detect(exact, frame), detect(quantized, frame)
        overlaps += pair_overlaps(a, b)
        boxes += len(a.scores) + len(b.scores)
    return overlaps, boxes


def tight_agreement(overlaps, boxes: int) -> float:
    """Matched pairs over all boxes (2 x pairs / boxes of both, 1 where neither has any), averaged over
    MATCH_IOUS: a pair counts at each threshold its IoU reaches.  overlaps: pair_overlaps' IoUs."""
    if not boxes:
        return 1.0
    overlaps = np.asarray(overlaps, dtype=float)
    return float(np.mean([2 * np.count_nonzero(overlaps >= t) / boxes for t in MATCH_IOUS]))


def _grouped_convolutions(graph) -> list[str]:
    """Names of the grouped (depthwise) convolutions of an ONNX graph: they stay FP32.  ONNX Runtime's int8
    grouped convolution is slower than its FP32 one on the CPUs measured here: quantizing soe-yolov8-n's one
    (the Sobel boundary attention) made the whole network 49.6 ms against 32.2 ms with it left out (FP32 42.1)."""
    return [n.name for n in graph.node if n.op_type == "Conv"
            and any(a.name == "group" and a.i > 1 for a in n.attribute)]


def _input_convolutions(graph) -> list[str]:
    """Names of the convolutions that read the image itself: they stay FP32.  Quantized, the first convolution
    cost the 30-epoch yolov8-p2-n 3.5 points of AP_small on bin-test200 (0.913 against FP32's 0.948: the boxes
    lose their tightness); kept FP32, 0.5 (0.943), where the rest of the stem FP32 as well gave 0.944 and the head
    or the neck FP32 0.916 and 0.913."""
    images = {i.name for i in graph.input}
    return [n.name for n in graph.node if n.op_type == "Conv" and n.input and n.input[0] in images]


def _looser(difference: float) -> str:
    """The smallest tolerance, in steps of 0.01, that accepts `difference` (a share of detections, 0-1; rounded
    to 1e-6 first, so that 1 - 0.93 asks for 0.07)."""
    return f"{np.ceil(round(100 * difference, 4)) / 100:g}"


def _check(fp32: bytes, int8: bytes, shape: tuple[int, int, int, int], calibration: Calibration, session,
           cfg) -> None:
    """Refuse an INT8 model whose detections (at the default threshold) on the check frames agree with FP32's
    (tight_agreement) less than 1 - tolerance."""
    if calibration.tolerance == float("inf"):
        return
    rest = calibration.frames[CALIBRATION_FRAMES:CALIBRATION_FRAMES + CHECK_FRAMES]
    check = rest or calibration.frames[:CHECK_FRAMES]
    exact, quantized = _SessionNet(session(fp32), cfg), _SessionNet(session(int8), cfg)
    agree = tight_agreement(*frame_overlaps(exact, quantized, (_fitted(frame, shape) for frame in check)))
    if agree < 1.0 - calibration.tolerance:
        raise ConfigError(f"backend=onnx-int8: the quantized network's detections agree with FP32's on only "
                          f"{100 * agree:.1f}% (matched at IoU 0.5-0.95, averaged; int8_tolerance "
                          f"{calibration.tolerance:g}: at least {100 * (1 - calibration.tolerance):.0f}%) on "
                          f"{len(check)} frames of {calibration.source}; use backend=onnx, or "
                          f"int8_tolerance={_looser(1 - agree)} to accept that difference knowingly")
