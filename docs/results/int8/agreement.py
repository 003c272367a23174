"""The INT8 check's two measures on its own check frames, for the shipped S0 trio quantized by both recipes:
every convolution but the grouped ones (the first recipe, which cost the 30-epoch weights 1.0-5.5 points of
AP_small) and with the first convolution FP32 as well (binpick's).  Agreement at IoU 0.5 alone (the check
until 2026-12-23) and averaged over IoU 0.5-0.95 (the check since), with the matched pairs' IoU.

Run from the repository root, after the README's calibration datagen commands (runs/data/calib-SCENE):
    python docs/results/int8/agreement.py > docs/results/int8/agreement.txt
"""

import hashlib

import numpy as np
import onnxruntime
import torch

from binpick.detector.proposer import make_proposer
from binpick.detector.yolo import int8
from binpick.detector.yolo.infer import detect
from binpick.detector.yolo.onnx_backend import OnnxDetector, export_onnx
from binpick.sim import files

SHAPE = (1, 3, 480, 640)
RECIPES = (("all but grouped convolutions int8", "qdq-u8s8-per-channel-fp32-grouped-conv", False),
           ("first convolution FP32 too", int8.RECIPE, True))


def quantized(fp32: bytes, calibration, recipe: str, first_fp32: bool) -> bytes:
    """The cached model of `recipe` (as int8.quantized_model keys it), or quantized now."""
    key = hashlib.sha256(b"".join([fp32, repr(SHAPE).encode(), calibration.digest().encode(),
                                   onnxruntime.__version__.encode(), recipe.encode()])).hexdigest()[:32]
    path = files.cache_dir("int8") / f"{key}.onnx"
    if path.is_file():
        return path.read_bytes()
    keep = int8._input_convolutions
    int8._input_convolutions = keep if first_fp32 else (lambda graph: [])
    try:
        return int8._quantize(fp32, SHAPE, calibration)
    finally:
        int8._input_convolutions = keep


def main() -> None:
    torch.set_grad_enabled(False)
    calibration = int8.calibration_from_datasets(",".join(
        f"runs/data/calib-{scene}" for scene in ("bin-v0", "bin-dense-v0", "conveyor-v0", "fixture-v0")))
    check = calibration.frames[int8.CALIBRATION_FRAMES:]
    print(f"{len(check)} check frames of {calibration.source}\n")
    print("| model | recipe | boxes (FP32 + INT8) | agreement at IoU 0.5 | averaged over IoU 0.5-0.95 | "
          "matched pairs' IoU, median / 10th percentile |")
    print("|---|---|---|---|---|---|")
    for name in ("yolov8-n", "yolov8-p2-n", "soe-yolov8-n"):
        net = make_proposer(name, backend="onnx").net
        fp32, sessions = export_onnx(net, SHAPE), OnnxDetector(net)
        exact = int8._SessionNet(sessions.session(fp32), net.cfg)
        for label, recipe, first_fp32 in RECIPES:
            model = int8._SessionNet(sessions.session(quantized(fp32, calibration, recipe, first_fp32)), net.cfg)
            overlaps, boxes = [], 0
            for frame in check:
                a, b = detect(exact, frame), detect(model, frame)
                overlaps += int8.pair_overlaps(a, b)
                boxes += len(a.scores) + len(b.scores)
            print(f"| {name} | {label} | {boxes} | {2 * len(overlaps) / boxes:.3f} | "
                  f"{int8.tight_agreement(overlaps, boxes):.3f} | {np.median(overlaps):.3f} / "
                  f"{np.percentile(overlaps, 10):.3f} |")


if __name__ == "__main__":
    main()
