"""backend=onnx-int8: the shipped network quantized on training frames detects as FP32 does, and a quantized
network that strays from FP32 is refused with one line."""

import numpy as np
import pytest
import torch

from binpick.detector.proposer import make_proposer
from binpick.detector.weights_file import WEIGHTS_DIR, load_weights
from binpick.detector.yolo.infer import detect
from binpick.detector.yolo.int8 import Calibration, agreement, calibration_from_datasets
from binpick.detector.yolo.onnx_backend import runner
from binpick.experiments.cli import main
from binpick.sim.errors import ConfigError

pytest.importorskip("onnxruntime")


@pytest.fixture(scope="module")
def calibration_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("int8")
    out = root / "calib"
    assert main(["datagen", "--scene", "bin-v0", "--frames", "6", "--splits", "1:0:0", "--seed", "3", "--out",
                 str(out), "--no-progress"]) == 0
    return out


@pytest.fixture(autouse=True)
def own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("BINPICK_CACHE", str(tmp_path / "cache"))


def test_int8_detects_as_fp32_does(calibration_set, tmp_path):
    frames = calibration_from_datasets(str(calibration_set)).frames
    assert len(frames) == 6
    exact = make_proposer("yolov8-n", backend="onnx")
    quantized = make_proposer("yolov8-n", backend="onnx-int8", calibration=str(calibration_set))
    assert quantized.label.endswith("(INT8)")
    image = frames[0]
    a, b = detect(exact.runner, image), detect(quantized.runner, image)
    matched, n_a, n_b = agreement(a, b)
    assert n_a >= 5 and 2 * matched / (n_a + n_b) >= 0.95
    assert len(list((tmp_path / "cache" / "int8").glob("*.onnx"))) == 1  # quantized once, then cached


def test_a_quantized_network_that_strays_is_refused(calibration_set):
    real = calibration_from_datasets(str(calibration_set)).frames
    dark = tuple((f // 16).astype(np.uint8) for f in real)  # ranges fitted to a dark scene: real frames saturate
    net = runner(load_weights(WEIGHTS_DIR / "yolov8-n.pt"), "onnx-int8",
                 Calibration(frames=dark * 6 + real[:2], source="dark frames"))
    with pytest.raises(ConfigError, match=r"detections agree with FP32.s on only 0\.0% \(matched at IoU 0\.5-0\.95, "
                                          r"averaged.* use backend=onnx, or int8_tolerance=1 to accept"):
        net(torch.zeros(1, 3, 480, 640))


@pytest.mark.parametrize("options, fragment", [
    ({"backend": "onnx-int8"}, "needs calibration=DATASET"),
    ({"backend": "onnx", "calibration": "x"}, "calibration is for backend=onnx-int8"),
    ({"backend": "onnx-int8", "calibration": "/no/such/dataset"}, "not a binpick dataset"),
])
def test_int8_without_training_frames_is_refused(options, fragment):
    with pytest.raises(ConfigError, match=fragment):
        make_proposer("yolov8-n", **options)


def test_test_frames_do_not_calibrate(tmp_path):
    out = tmp_path / "test-only"
    assert main(["datagen", "--scene", "bin-v0", "--frames", "2", "--splits", "0:0:1", "--out", str(out),
                 "--no-progress"]) == 0
    with pytest.raises(ConfigError, match="no training frames"):
        make_proposer("yolov8-n", backend="onnx-int8", calibration=str(out))


def test_the_bench_times_int8_without_training_frames():
    """bench --detectors times untrained networks: INT8 calibrated on random frames, its latency alone."""
    from binpick.detector.yolo.config import ModelConfig
    from binpick.detector.yolo.model import Detector
    from binpick.detector.yolo.profile import profile

    torch.manual_seed(0)
    model = Detector(ModelConfig(variant="yolov8", num_classes=2, class_ids=(4, 7))).eval()
    p = profile(model, 64, 96, runs=3, warmup=1, backend="onnx-int8")
    assert p["backend"] == "onnx-int8" and p["latency_ms_median"] > 0 and p["input"] == [64, 96]


def test_grouped_convolutions_and_the_first_stay_fp32():
    """ONNX Runtime's int8 grouped convolution is slower than FP32's here: S0's Sobel attention stays FP32; so does
    the convolution reading the image (quantized, it cost the boxes their tightness); every other one is int8."""
    import onnx

    from binpick.detector.yolo.config import ModelConfig
    from binpick.detector.yolo.int8 import quantized_model
    from binpick.detector.yolo.model import Detector
    from binpick.detector.yolo.onnx_backend import OnnxDetector, export_onnx

    torch.manual_seed(0)
    model = Detector(ModelConfig(variant="soe-yolov8", num_classes=2, class_ids=(4, 7))).eval()
    shape = (1, 3, 64, 96)
    frames = tuple(np.random.default_rng(k).integers(0, 256, (64, 96, 3), np.uint8) for k in range(4))
    runner_ = OnnxDetector(model, threads=1)
    graph = onnx.load_from_string(quantized_model(export_onnx(model, shape), shape,
                                                  Calibration(frames=frames, tolerance=float("inf")),
                                                  runner_.session, model.cfg)).graph
    made_by = {out: n.op_type for n in graph.node for out in n.output}
    grouped = [n for n in graph.node if n.op_type == "Conv" and any(a.name == "group" and a.i > 1 for a in n.attribute)]
    first = [n for n in graph.node if n.op_type == "Conv" and n.input[0] == "images"]
    plain = [n for n in graph.node if n.op_type == "Conv" and n not in grouped and n not in first]
    assert grouped and all(made_by.get(n.input[1]) != "DequantizeLinear" for n in grouped)
    assert len(first) == 1 and made_by.get(first[0].input[1]) != "DequantizeLinear"
    assert plain and all(made_by.get(n.input[1]) == "DequantizeLinear" for n in plain)


def test_loose_boxes_do_not_agree(calibration_set):
    """Boxes that all still overlap FP32's by IoU 0.5 but have lost their tightness (the fully quantized S0 trio's
    failure) agree at IoU 0.5 and not over 0.5-0.95, which the check asks."""
    from binpick.detector.yolo.infer import Detections
    from binpick.detector.yolo.int8 import MATCH_IOUS, pair_overlaps, tight_agreement

    frame = calibration_from_datasets(str(calibration_set)).frames[0]
    exact = detect(make_proposer("yolov8-n", backend="onnx").runner, frame)
    assert len(exact.scores) >= 5
    centre, half = (exact.boxes[:, :2] + exact.boxes[:, 2:]) / 2, (exact.boxes[:, 2:] - exact.boxes[:, :2]) / 2
    loose = Detections(boxes=np.hstack([centre - 1.2 * half, centre + 1.2 * half]), scores=exact.scores,
                       classes=exact.classes, centers=exact.centers, reliability=exact.reliability)
    overlaps, boxes = pair_overlaps(exact, loose), 2 * len(exact.scores)
    assert agreement(exact, loose) == (len(exact.scores),) * 3  # every box pairs at IoU 0.5 ...
    np.testing.assert_allclose(overlaps, 1 / 1.2 ** 2, rtol=1e-5)  # ... at IoU 0.69 (float32 boxes)
    assert tight_agreement(overlaps, boxes) == pytest.approx(sum(t <= 1 / 1.2 ** 2 for t in MATCH_IOUS) / 10)  # 0.4
    assert tight_agreement(pair_overlaps(exact, exact), boxes) == 1.0
    assert tight_agreement([], 0) == 1.0


@pytest.mark.parametrize("agree, asked", [(0.922, "0.08"), (0.93, "0.07"), (0.0, "1")])
def test_a_refusal_asks_for_the_smallest_tolerance_that_accepts(agree, asked):
    from binpick.detector.yolo.int8 import _looser

    assert _looser(1 - agree) == asked
