"""The INT8 check's two measures on its own check frames, for the shipped S0 trio quantized three ways: every
convolution but the grouped ones int8 (the first recipe, which cost the 30-epoch weights 1.0-5.5 points of
AP_small), with the first convolution FP32 as well (binpick's recipe), and every convolution int8 with 7-bit
weights (ONNX Runtime's reduce_range, against the saturation of AVX2's u8 x s8 pair sums).  Agreement at IoU 0.5
alone (the check until 2026-12-23) and averaged over IoU 0.5-0.95 (the check since), and the matched pairs' IoU.

Run from the repository root, after the README's calibration datagen commands (runs/data/calib-SCENE):
    python docs/results/int8/agreement.py > docs/results/int8/agreement.txt
"""

import numpy as np
import torch

from binpick.detector.proposer import make_proposer
from binpick.detector.yolo import int8
from binpick.detector.yolo.onnx_backend import OnnxDetector, export_onnx

SHAPE = (1, 3, 480, 640)
RECIPES = (("all but grouped convolutions int8", {"first_fp32": False}),
           ("first convolution FP32 too (binpick's)", {}),
           ("all but grouped int8, 7-bit weights", {"first_fp32": False, "reduce_range": True}))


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
        for label, options in RECIPES:
            model = int8._SessionNet(sessions.session(int8._quantize(fp32, SHAPE, calibration, **options)), net.cfg)
            overlaps, boxes = int8.frame_overlaps(exact, model, check)
            print(f"| {name} | {label} | {boxes} | {2 * len(overlaps) / boxes:.3f} | "
                  f"{int8.tight_agreement(overlaps, boxes):.3f} | {np.median(overlaps):.3f} / "
                  f"{np.percentile(overlaps, 10):.3f} |", flush=True)


if __name__ == "__main__":
    main()
