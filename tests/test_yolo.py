import dataclasses

import numpy as np
import pytest
import torch

from binpick.detector.weights_file import load_weights, save_weights
from binpick.detector.yolo.assigner import TaskAlignedAssigner
from binpick.detector.yolo.config import ModelConfig, SOEConfig
from binpick.detector.yolo.infer import detect, nms
from binpick.detector.yolo.loss import DetectionLoss, Targets
from binpick.detector.yolo.model import Detector, anchor_points, count_parameters

# Tiny tensors: one thread is fastest, and immune to a busy machine's thread contention.
torch.set_num_threads(1)


@pytest.mark.parametrize("variant, levels", [("yolov8", 3), ("yolov8-p2", 4)])
def test_forward_backward_shapes(variant, levels):
    torch.manual_seed(0)
    cfg = ModelConfig(variant=variant, num_classes=3)
    model = Detector(cfg)
    x = torch.rand(2, 3, 64, 96)
    maps = model(x)
    assert len(maps) == levels
    for m, s in zip(maps, cfg.strides, strict=True):
        assert m.shape == (2, 4 * cfg.reg_max + 3, 64 // s, 96 // s)
    sum(m.sum() for m in maps).backward()
    assert all(p.grad is not None for p in model.parameters())


def test_scales_and_variants_differ_in_size():
    n = count_parameters(Detector(ModelConfig(scale="n")))
    s = count_parameters(Detector(ModelConfig(scale="s")))
    assert 2.5e6 < n < 3.5e6 and s > 3 * n  # YOLOv8n is ~3.2 M with 80 classes
    assert ModelConfig.from_name("yolov8-p2-n") == ModelConfig(variant="yolov8-p2", scale="n")
    with pytest.raises(ValueError, match="valid: yolov8, yolov8-p2"):
        ModelConfig(variant="yolov9")


def test_bad_images_raise_clear_errors():
    model = Detector(ModelConfig())
    with pytest.raises(ValueError, match="multiples of 32"):
        model(torch.rand(1, 3, 50, 64))
    with pytest.raises(ValueError, match="float"):
        model(torch.zeros(1, 3, 64, 64, dtype=torch.uint8))
    with pytest.raises(ValueError, match="uint8"):
        detect(model, np.zeros((64, 64, 3), np.float32))


def test_assigner_on_hand_made_boxes():
    # One 16 px box on a 32 x 32 image at stride 8: anchors at 4, 12, 20, 28 px.
    points, _ = anchor_points([torch.zeros(1, 1, 4, 4)], [8])
    A = len(points)
    scores = torch.full((1, A, 2), 0.5)
    gt = torch.tensor([[[8.0, 8.0, 24.0, 24.0]]])
    pred = torch.tensor([[8.0, 8.0, 24.0, 24.0]]).expand(1, A, 4).clone()
    a = TaskAlignedAssigner(topk=3)(scores, pred, points, torch.tensor([[1]]), gt, torch.tensor([[True]]))
    inside = {(12.0, 12.0), (20.0, 12.0), (12.0, 20.0), (20.0, 20.0)}
    chosen = {tuple(points[i].tolist()) for i in torch.nonzero(a.foreground[0]).flatten()}
    assert len(chosen) == 3 and chosen <= inside  # top-k of the anchors inside the box
    assert torch.all(a.scores[0, a.foreground[0], 0] == 0) and torch.all(a.scores[0, a.foreground[0], 1] > 0)
    # Two boxes claiming one anchor: it goes to the one it overlaps most.
    gt2 = torch.tensor([[[8.0, 8.0, 24.0, 24.0], [10.0, 10.0, 14.0, 14.0]]])
    pred2 = torch.tensor([[10.0, 10.0, 14.0, 14.0]]).expand(1, A, 4).clone()
    a2 = TaskAlignedAssigner(topk=1)(scores, pred2, points, torch.tensor([[0, 1]]), gt2, torch.tensor([[True, True]]))
    anchor = int(torch.nonzero((points == torch.tensor([12.0, 12.0])).all(1))[0])
    assert a2.foreground[0, anchor] and a2.gt_index[0, anchor] == 1


def test_nms_known_answer():
    boxes = torch.tensor([[0, 0, 10, 10], [1, 1, 11, 11], [20, 20, 30, 30]], dtype=torch.float32)
    assert nms(boxes, torch.tensor([0.9, 0.8, 0.7]), 0.5).tolist() == [0, 2]
    # IoU exactly at the threshold is suppressed only above it: [0, 0, 10, 10] and [0, 0, 10, 5] overlap by 0.5
    halves = torch.tensor([[0, 0, 10, 10], [0, 0, 10, 5]], dtype=torch.float32)
    assert nms(halves, torch.tensor([0.9, 0.8]), 0.5).tolist() == [0, 1]
    assert nms(halves, torch.tensor([0.9, 0.8]), 0.49).tolist() == [0]


def test_the_network_input_is_the_image_in_0_1_padded_to_32():
    """Every 8-bit level maps to torch's own float32 level / 255; the padding is zeros."""
    from binpick.detector.yolo.infer import network_input

    levels = np.arange(256, dtype=np.uint8).reshape(16, 16, 1).repeat(3, axis=2)
    levels[..., 1] = levels[..., 0].T  # channels kept apart
    x = network_input(levels)
    assert x.shape == (1, 3, 32, 32) and x.dtype == torch.float32
    want = torch.from_numpy(levels).permute(2, 0, 1).float() / 255.0
    assert torch.equal(x[0, :, :16, :16], want)
    assert not x[0, :, 16:].any() and not x[0, :, :, 16:].any()


def test_loss_falls_on_a_tiny_overfit_set():
    torch.manual_seed(0)
    cfg = ModelConfig()
    model, loss_fn = Detector(cfg), DetectionLoss(cfg)
    x = torch.rand(2, 3, 96, 96)
    labels = torch.tensor([[0, 1], [2, 0]])
    boxes = torch.tensor([[[10.0, 10, 40, 30], [50, 50, 85, 85]], [[5.0, 40, 45, 62], [0, 0, 0, 0]]])
    valid = torch.tensor([[True, True], [True, False]])
    opt = torch.optim.AdamW(model.parameters(), lr=2e-3)
    first = None
    targets = Targets(labels=labels, boxes=boxes, valid=valid)
    for _ in range(30):
        loss, _ = loss_fn(model(x), targets)
        first = float(loss.detach()) if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(loss.detach()) < 0.35 * first


def test_weights_round_trip_and_bad_files(tmp_path):
    model = Detector(ModelConfig(variant="yolov8-p2"))
    path = tmp_path / "w.pt"
    save_weights(model, path)
    loaded = load_weights(path)
    assert loaded.cfg == model.cfg
    for a, b in zip(model.state_dict().values(), loaded.state_dict().values(), strict=True):
        assert torch.equal(a.half().to(a.dtype) if a.is_floating_point() else a, b)  # stored in half precision
    assert path.stat().st_size < 7e6
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable weights file"):
        load_weights(tmp_path / "bad.pt")
    torch.save({"format": "other"}, tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="not a binpick detector weights file"):
        load_weights(tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="no weights at"):
        load_weights(tmp_path / "missing.pt")
    with pytest.raises(ValueError, match="not a binpick-msgd-1 one"):
        load_weights(path, "binpick-msgd-1")


def test_soe_variant_trains_with_grasp_targets():
    torch.manual_seed(0)
    cfg = ModelConfig(variant="soe-yolov8")
    assert cfg.soe == SOEConfig() and cfg.strides == (4, 8, 16, 32)
    model, loss_fn = Detector(cfg), DetectionLoss(cfg)
    x = torch.rand(2, 3, 96, 96)
    t = Targets(labels=torch.tensor([[0, 1], [2, 0]]),
                boxes=torch.tensor([[[10.0, 10, 40, 30], [50, 50, 85, 85]], [[5.0, 40, 45, 62], [0, 0, 0, 0]]]),
                valid=torch.tensor([[True, True], [True, False]]),
                centers=torch.tensor([[[22.0, 20], [67, 68]], [[25.0, 50], [0, 0]]]),
                small=torch.tensor([[1.0, 0.0], [1.0, 0.0]]))
    maps = model(x, t.small_prior())
    assert cfg.aux_channels == 3 and all(m.shape[1] == 4 * cfg.reg_max + cfg.num_classes + 3 for m in maps)
    opt = torch.optim.AdamW(model.parameters(), lr=2e-3)
    first = None
    for _ in range(30):
        loss, parts = loss_fn(model(x, t.small_prior()), t)
        first = float(loss.detach()) if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert {"bd", "grasp"} <= set(parts) and float(loss.detach()) < 0.5 * first
    model.eval()
    d = detect(model, (np.random.default_rng(0).random((96, 96, 3)) * 255).astype(np.uint8), conf=0.0)
    assert d.centers.shape == (len(d.scores), 2)
    assert np.all(d.reliability >= cfg.soe.min_boundary_reliability)


def test_each_s0_lambda_weighs_its_own_loss_term():
    """S0's eq. 12: the total is YOLOv8's terms plus lambda_2 L_bd + lambda_3 L_grasp + lambda_4 L_cons, and lambda_1
    weighs small objects in the box terms; changing one lambda moves the total by its own term only."""
    torch.manual_seed(0)
    cfg = ModelConfig(variant="soe-yolov8")
    model = Detector(cfg)
    t = Targets(labels=torch.tensor([[0, 1]]), boxes=torch.tensor([[[10.0, 10, 40, 30], [50, 50, 85, 85]]]),
                valid=torch.tensor([[True, True]]), centers=torch.tensor([[[22.0, 20], [67, 68]]]),
                small=torch.tensor([[1.0, 0.0]]), instance=torch.tensor([[0, 1]]))
    x = torch.rand(1, 3, 96, 96)
    with torch.no_grad():
        maps = model(x, t.small_prior())

    def loss(**lambdas):
        c = dataclasses.replace(cfg, soe=dataclasses.replace(cfg.soe, **lambdas))
        total, parts = DetectionLoss(c)(maps, t)
        return float(total), parts

    base, parts = loss()
    assert parts["grasp"] > 0 and parts["bd"] > 0
    for name, part, default in (("lambda_grasp", "grasp", 1.0), ("lambda_bd", "bd", 0.5)):
        moved, _ = loss(**{name: default + 2.0})
        assert moved - base == pytest.approx(2.0 * parts[part] * x.shape[0], rel=1e-4)  # total is times the batch
    heavier, parts_small = loss(lambda_small=3.0)
    assert parts_small["box"] > parts["box"] and heavier > base
    with pytest.raises(ValueError, match="lambda_small/bd/grasp/cons must be finite and >= 0"):
        SOEConfig(lambda_grasp=-1.0)


def test_a_label_names_the_loss_weights_set_away_from_their_defaults():
    # two trainings that differ only in lambda_3 (s0-lambda3-seeds) must not write rows under one label
    assert ModelConfig(variant="soe-yolov8").label == "soe-yolov8-n"
    assert ModelConfig(variant="soe-yolov8", soe=SOEConfig(lambda_grasp=10.0)).label == "soe-yolov8-n lambda_grasp=10"
    both = ModelConfig(variant="soe-yolov8", soe=SOEConfig(fusion=False, lambda_grasp=3.0, kappa=0.2))
    assert both.label == "soe-yolov8-n w/o fusion; kappa=0.2, lambda_grasp=3"
    assert ModelConfig(variant="soe-yolov8", soe=SOEConfig(lambda_grasp=1.0)).label == "soe-yolov8-n"


MODULE_SWITCHES = ["p2", "fusion", "boundary_attention", "scale_calibration", "reliability_head", "grasp_refinement"]


@pytest.mark.parametrize("switch", MODULE_SWITCHES)
def test_each_ablation_switch_removes_its_module(switch):
    full = Detector(ModelConfig(variant="soe-yolov8"))
    off = {switch: False, **({"scale_aware_assign": False} if switch == "reliability_head" else {})}
    ablated = Detector(ModelConfig(variant="soe-yolov8", soe=SOEConfig(**off)))
    assert count_parameters(ablated) != count_parameters(full)
    assert ablated.cfg.label == f"soe-yolov8-n w/o {', '.join(off)}"
    if switch == "p2":
        assert ablated.cfg.strides == (8, 16, 32) and len(ablated(torch.rand(1, 3, 64, 64))) == 3
    p2 = count_parameters(Detector(ModelConfig(variant="yolov8-p2")))
    assert p2 < count_parameters(full)  # without every enhancement it is the plain P2 model
    none = SOEConfig(**{k: False for k in MODULE_SWITCHES if k != "p2"}, scale_aware_assign=False)
    assert count_parameters(Detector(ModelConfig(variant="soe-yolov8", soe=none))) == p2
    with pytest.raises(ValueError, match="needs reliability_head"):
        SOEConfig(reliability_head=False)


def test_light_p2_head_is_narrower_only_at_stride_4():
    light, full = (Detector(ModelConfig(variant="yolov8-p2", light_p2_head=b)) for b in (True, False))
    width = [seq[0].conv.out_channels for seq in light.head.loc]
    assert width == [32, 64, 64, 64] and [seq[0].conv.out_channels for seq in full.head.loc] == [64] * 4
    assert count_parameters(light) < count_parameters(full)


def test_consistency_loss_is_zero_for_predictions_that_follow_the_motion():
    """L_cons (eq. 13) on a pair of frames: zero where frame t's prediction moved by the true
    motion is frame t+1's, positive where it is not, and relaxed for large motion."""
    from binpick.detector.yolo.assigner import Assignment

    A = 4
    h = torch.zeros(2, A, 6)
    h[0, 0] = torch.tensor([10.0, 10, 30, 30, 20, 20])
    h[1, 1] = torch.tensor([15.0, 10, 35, 30, 25, 20])  # moved 5 px in u
    a = Assignment(boxes=torch.zeros(2, A, 4), scores=torch.zeros(2, A, 1), foreground=torch.zeros(2, A, dtype=bool),
                   gt_index=torch.zeros(2, A, dtype=torch.long))
    a.scores[0, 0], a.scores[1, 1] = 1.0, 1.0
    a.foreground[0, 0], a.foreground[1, 1] = True, True
    t = Targets(labels=torch.zeros(2, 1, dtype=torch.long),
                boxes=torch.tensor([[[10.0, 10, 30, 30]], [[15.0, 10, 35, 30]]]),
                valid=torch.ones(2, 1, dtype=bool), centers=torch.tensor([[[20.0, 20]], [[25.0, 20]]]),
                instance=torch.tensor([[7], [7]]), pairs=torch.tensor([[0, 1]]))
    assert float(DetectionLoss._consistency(h, a, t, kappa=0.05)) == pytest.approx(0.0, abs=1e-6)
    h[1, 1, 4] += 2.0  # the grasp centre flickers 2 px
    assert float(DetectionLoss._consistency(h, a, t, kappa=0.0)) == pytest.approx(2.0 / 20)
    assert float(DetectionLoss._consistency(h, a, t, kappa=0.05)) == pytest.approx(2.0 / 20 * np.exp(-0.25))
    other = Targets(**{**t.__dict__, "instance": torch.tensor([[7], [8]])})  # different parts: no term
    assert float(DetectionLoss._consistency(h, a, other, kappa=0.05)) == 0.0


def test_scale_aware_assignment_prefers_small_objects_with_boundary_evidence():
    points, _ = anchor_points([torch.zeros(1, 1, 4, 4)], [8])
    A = len(points)
    scores = torch.full((1, A, 1), 0.5)
    gt = torch.tensor([[[0.0, 0.0, 32.0, 32.0]]])
    pred = gt.expand(1, A, 4).clone()
    boundary = torch.zeros(1, A)
    boundary[0, 5] = 1.0  # one anchor with strong boundary evidence
    args = (scores, pred, points, torch.tensor([[0]]), gt, torch.tensor([[True]]))
    plain = TaskAlignedAssigner(topk=1)(*args)
    aware = TaskAlignedAssigner(topk=1)(*args, (torch.tensor([[1.0]]), boundary, 0.45, 0.30))
    assert torch.nonzero(aware.foreground[0]).flatten().tolist() == [5]
    no_boundary = TaskAlignedAssigner(topk=1)(*args, (torch.tensor([[1.0]]), boundary, 0.45, 0.0))
    assert torch.equal(no_boundary.foreground, plain.foreground)  # the scale term alone keeps the ranking


def test_train_checkpoints_and_resumes(tmp_path):
    from binpick.detector.yolo.train import TrainConfig, train
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.sim.config import SceneConfig

    data = tmp_path / "data"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=3, width=128, height=96), frames=10, seed=1),
             data, progress=False)
    cfg = TrainConfig(model="yolov8-n", data=str(data), out=str(tmp_path / "run"), epochs=1, batch=2, crop=64,
                      iters=2, val_frames=1)
    with pytest.raises(ValueError, match="unknown soe option 'fuson'; valid:"):
        TrainConfig(model="soe-yolov8-n", data=str(data), out="x", soe={"fuson": False})
    with pytest.raises(ValueError, match="belong to the soe-yolov8 variant"):
        TrainConfig(model="yolov8-n", data=str(data), out="x", soe={"fusion": False})
    first = train(cfg, progress=False)
    assert first["epochs_run"] == 1 and (tmp_path / "run" / "last.pt").exists()
    assert (tmp_path / "run" / "log.csv").read_text().startswith("epoch,lr,box,cls,dfl")
    trained = load_weights(tmp_path / "run" / "best.pt").cfg
    assert trained.name == "yolov8-n" and set(trained.class_ids) <= {0, 1, 2}  # the classes bin-v0 labels
    where = load_weights(tmp_path / "run" / "best.pt").weights_extra["trained_on"]  # each file says where it learnt
    assert where["device"] == "cpu" and where["torch"] == torch.__version__ and where["device_name"]
    with pytest.raises(ValueError, match="--resume"):
        train(cfg, progress=False)
    again = train(cfg, resume=True, progress=False)  # nothing left to do: the history comes back
    assert again["history"] == first["history"]
    # The weights record their training scenes; eval warns where a test split is made of them, not elsewhere.
    from binpick.experiments.eval_run import evaluate

    weights = {"weights": str(tmp_path / "run" / "best.pt")}
    recorded = load_weights(tmp_path / "run" / "best.pt").weights_extra["training_data"][0]
    assert recorded["dataset"] == "data" and sum(map(len, recorded["scenes"].values())) == 7  # 7 of 10 sequences
    seen = evaluate("yolov8-n", data, "train", tmp_path / "e1", weights)["overlap_warning"]
    assert seen.startswith("warning: 7 of 7 test scenes")
    assert evaluate("yolov8-n", data, "test", tmp_path / "e2", weights)["overlap_warning"] is None


def test_crops_mosaics_and_flips_keep_boxes_on_their_parts(tmp_path):
    from binpick.detector.yolo.data import DetectionSamples
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.sim.config import SceneConfig

    data = tmp_path / "data"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=6, width=320, height=240), frames=3, seed=2),
             data, progress=False)
    samples = DetectionSamples([data], "train", (0, 1, 2), crop=128, mosaic=0.5, seed=0)
    seen = 0
    for _ in range(20):
        img, labels, objects = samples.sample()
        assert img.shape == (3, 128, 128) and len(labels) == len(objects)
        for x0, y0, x1, y1, u, v, small, _instance in objects.tolist():
            assert 0 <= x0 < x1 <= 128 and 0 <= y0 < y1 <= 128 and small in (0.0, 1.0)
            assert x0 - 3 <= u <= x1 + 3 and y0 - 3 <= v <= y1 + 3  # the grasp centre moves with its box
            patch = img[:, int(y0):int(y1), int(x0):int(x1)]
            assert patch.std() > 0.02  # a part, not bare floor
            seen += 1
    assert seen > 10
    with pytest.raises(ValueError, match="smaller --imgsz"):
        DetectionSamples([data], "train", (0, 1, 2), crop=320)
    assert not samples.has_pairs  # single-frame sequences


def test_pairs_of_consecutive_frames_share_the_window(tmp_path):
    from binpick.detector.yolo.data import DetectionSamples
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.sim.config import scene_config

    data = tmp_path / "conveyor"
    config = dataclasses.replace(scene_config("conveyor-v0"), width=320, height=240, belt_speed=0.2)
    generate(DatagenSpec(scene="conveyor-v0", scene_config=config,
                         frames=6, sequence_length=3, seed=3, split_ratios=(1, 0, 0)), data, progress=False)
    samples = DetectionSamples([data], "train", tuple(range(9)), crop=128, mosaic=0.0, seed=0)
    assert samples.has_pairs
    images, t = samples.batch(4, pairs=1)
    assert images.shape == (4, 3, 128, 128) and t.pairs.tolist() == [[2, 3]]
    moved = []
    for g in range(t.labels.shape[1]):
        if t.valid[2, g]:
            j = torch.nonzero((t.instance[3] == t.instance[2, g]) & t.valid[3]).flatten()
            if len(j):
                moved.append(float((t.centers[3, j[0]] - t.centers[2, g]).norm()))
    assert moved and max(moved) < 15  # the same part, a frame later, a few px along the belt


def test_onnx_backend_matches_torch_and_detects_alike():
    from binpick.detector.yolo.onnx_backend import OnnxDetector, runner

    torch.manual_seed(0)
    model = Detector(ModelConfig(variant="soe-yolov8", num_classes=2, class_ids=(4, 7))).eval()
    x = torch.rand(1, 3, 64, 96)
    ort = OnnxDetector(model, threads=1)
    with torch.no_grad():
        for ours, theirs in zip(model(x), ort(x), strict=True):
            assert ours.shape == theirs.shape and torch.allclose(ours, theirs, atol=1e-3)
    image = (np.random.default_rng(0).random((64, 96, 3)) * 255).astype(np.uint8)
    plain = Detector(ModelConfig(variant="yolov8-p2", num_classes=2, class_ids=(4, 7))).eval()  # no reliability gate
    a, b = detect(plain, image, conf=0.0), detect(OnnxDetector(plain, threads=1), image, conf=0.0)
    # An untrained network's scores tie to 1e-10 but for the best: which of the tied boxes NMS keeps follows the
    # last digits, which differ between torch and ONNX Runtime (and between CPUs).  The best box is the same.
    assert len(a.scores) and len(b.scores) and abs(a.scores[0] - b.scores[0]) < 1e-5 and a.scores[0] > 2 * a.scores[1]
    assert np.allclose(a.boxes[0], b.boxes[0], atol=1e-2) and a.classes[0] == b.classes[0]
    assert set(a.classes) <= {4, 7} and set(b.classes) <= {4, 7}  # global class ids, not output indices
    with pytest.raises(ValueError, match="multiples of 32"):
        ort(torch.rand(1, 3, 50, 64))
    with pytest.raises(ValueError, match="valid: torch, onnx"):
        runner(model, "tensorrt")


def test_report_puts_ablated_models_beside_the_full_one(tmp_path):
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.experiments.eval_run import evaluate
    from binpick.experiments.report import write_report
    from binpick.sim.config import SceneConfig

    data = tmp_path / "data"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=3, width=128, height=96), frames=2, seed=1,
                         split_ratios=(0, 0, 1)), data, progress=False)
    recipe = {"train_config": {"epochs": 3, "iters": 5}}
    for name, soe in (("full", SOEConfig()), ("nofusion", SOEConfig(fusion=False))):
        torch.manual_seed(0)
        save_weights(Detector(ModelConfig(variant="soe-yolov8", soe=soe)), tmp_path / f"{name}.pt", recipe)
        evaluate("soe-yolov8-n", data, "test", tmp_path / f"ev-{name}", {"weights": str(tmp_path / f"{name}.pt")})
    text = write_report([tmp_path / "ev-nofusion", tmp_path / "ev-full"], tmp_path / "rep")
    table = text.split("## Ablation (3 epochs x 5 iters; detection on data/test)")[1]
    rows = [line for line in table.splitlines() if line.startswith("| soe")]
    assert [r.split(" | ")[0] for r in rows] == ["| soe-yolov8-n", "| soe-yolov8-n w/o fusion"]
    assert (tmp_path / "rep" / "ablation.csv").is_file()


def test_fine_tuning_starts_from_the_shipped_weights_and_checks_they_fit(tmp_path):
    from binpick.detector.weights_file import WEIGHTS_DIR
    from binpick.detector.yolo.train import TrainConfig, train
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.sim.config import SceneConfig, scene_config

    data = tmp_path / "heap"
    heap = scene_config("heap-v0").replace(parts=12, width=128, height=96)
    generate(DatagenSpec(scene="heap-v0", scene_config=heap, frames=6, seed=1), data, progress=False)
    shipped = WEIGHTS_DIR / "yolov8-n.pt"
    cfg = TrainConfig(model="yolov8-n", data=str(data), out=str(tmp_path / "ft"), epochs=1, batch=2, crop=64,
                      iters=1, val_frames=1, init=str(shipped))
    train(cfg, progress=False)
    tuned = load_weights(tmp_path / "ft" / "best.pt")
    start = load_weights(shipped)
    assert tuned.cfg.class_ids == start.cfg.class_ids  # the shipped network's classes, not only the data's
    assert tuned.weights_extra["initial_weights"]["path"] == str(shipped)
    changed = [k for k, v in tuned.state_dict().items() if v.is_floating_point()
               and not torch.equal(v, start.state_dict()[k])]
    assert changed, "one step of fine-tuning moves the weights"
    with pytest.raises(ValueError, match="holds another network than --model yolov8-p2-n"):
        train(dataclasses.replace(cfg, model="yolov8-p2-n", out=str(tmp_path / "bad")), progress=False)
    household = tmp_path / "household"
    generate(DatagenSpec(scene="household-v0", scene_config=SceneConfig(workcell="table", parts=2, width=128,
                                                                       height=96, camera_mount="wrist", fovy=58.0,
                                                                       tray_size=(0.5, 0.4),
                                                                       part_types=("cup", "stick")),
                         frames=4, seed=1), household, progress=False)
    with pytest.raises(ValueError, match="detects no"):
        train(dataclasses.replace(cfg, data=(str(household),), out=str(tmp_path / "bad2")), progress=False)


def test_a_training_run_folder_trains_in_one_process_at_a_time(tmp_path):
    """Two trainings of one --out at once would write each other's checkpoints: the second is refused, naming
    the first's pid, before it reads any data; the device is checked before that."""
    from binpick.detector.msgd.train import MSGDTrainConfig, train_msgd
    from binpick.detector.yolo.train import TrainConfig, train
    from binpick.sim import files

    out = tmp_path / "run"
    runs = [lambda: train(TrainConfig(model="yolov8-n", data="no-data", out=str(out)), progress=False),
            lambda: train_msgd(MSGDTrainConfig(data="no-data", out=str(out)), progress=False)]
    with files.run_lock(out):
        for run in runs:
            with pytest.raises(ValueError, match=r"in use by another binpick run \(pid \d+\)"):
                run()
    with pytest.raises(ValueError, match="--device must be cpu, cuda or cuda:N, got 'gpu'"):
        train(TrainConfig(model="yolov8-n", data="no-data", out=str(out)), progress=False, device="gpu")
    assert not out.exists()  # nothing was left behind


def test_the_lambda3_probe_fine_tunes_at_each_weight_and_measures_on_validation(tmp_path, monkeypatch):
    import importlib.util
    import json
    import sys
    from pathlib import Path

    from binpick.detector.weights_file import WEIGHTS_DIR
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.sim.config import SceneConfig

    data = tmp_path / "bin"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=4, width=320, height=240), frames=6, seed=1,
                         split_ratios=(0.5, 0.5, 0)), data, progress=False)
    path = Path(__file__).parents[1] / "examples" / "s0_lambda3_probe.py"
    spec = importlib.util.spec_from_file_location("s0_lambda3_probe", path)
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    monkeypatch.setattr(sys, "argv", ["probe", "--weights", str(WEIGHTS_DIR / "soe-yolov8-n.pt"), "--data", str(data),
                                      "--lambda3", "0", "50", "--iters", "2", "--frames", "3", "--crop", "160", "--out",
                                      str(tmp_path / "out")])
    probe.main()
    record = json.loads((tmp_path / "out" / "probe.json").read_text())
    assert [r["lambda3"] for r in record["rows"]] == [0.0, 50.0] and record["before"]["centre_error_px"]
    zero, heavy = (r["centre_error_px"] for r in record["rows"])
    # the weight reaches the loss: the same batches give other steps (and may match other parts' detections)
    assert zero and heavy and zero != heavy
    table = (tmp_path / "out" / "probe.md").read_text()
    assert all(f"| {t} (" in table for t in record["before"]["centre_error_px"])


def test_a_model_with_an_input_size_sees_the_frame_resized_and_answers_in_frame_px():
    from binpick.detector.yolo.infer import fitted

    with pytest.raises(ValueError, match="multiple of 32"):
        ModelConfig(input_size=(400, 416))
    with pytest.raises(ValueError, match=r"\(W, H\)"):
        ModelConfig(input_size=416)
    sized = ModelConfig(num_classes=2, input_size=[128, 96])  # as a weights file's JSON gives it
    assert sized.input_size == (128, 96) and ModelConfig.from_dict(sized.to_dict()) == sized
    assert "input_size" not in ModelConfig().to_dict()  # older weights files read back equal
    torch.manual_seed(0)
    plain = Detector(dataclasses.replace(sized, input_size=None)).eval()
    resizing = Detector(sized).eval()
    resizing.load_state_dict(plain.state_dict())
    rng = np.random.default_rng(0)
    frame = np.kron(rng.integers(0, 255, (18, 32, 3)), np.ones((8, 8, 1))).astype(np.uint8)  # 256 x 144 px
    got = detect(resizing, frame, conf=0.0)
    small = detect(plain, fitted(frame, (128, 96)), conf=0.0)  # the same network on the resized frame
    scale = np.array([2.0, 1.5], np.float32)
    np.testing.assert_allclose(got.boxes, np.clip(small.boxes * np.tile(scale, 2), 0, [256, 144, 256, 144]),
                               atol=1e-3)
    np.testing.assert_allclose(got.centers, small.centers * scale, atol=1e-3)
    np.testing.assert_array_equal(got.scores, small.scores)
    assert got.boxes[:, 2].max() > 128  # frame px: beyond the network input's width


def test_training_frames_are_resized_to_the_input_size_with_their_boxes(tmp_path):
    from binpick.detector.weights_file import load_weights
    from binpick.detector.yolo.data import DetectionSamples
    from binpick.detector.yolo.train import TrainConfig, train
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.sim.config import SceneConfig

    data = tmp_path / "data"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=4, width=256, height=192), frames=10, seed=1),
             data, progress=False)
    full = DetectionSamples([data], "train", (0, 1, 2), crop=64, seed=0)
    half = DetectionSamples([data], "train", (0, 1, 2), crop=64, seed=0, input_size=(128, 128))
    assert full.images[0].shape == (192, 256, 3) and half.images[0].shape == (128, 128, 3)
    for a, b in zip(full.objects, half.objects, strict=True):
        np.testing.assert_allclose(b, a * np.array([0.5, 2 / 3, 0.5, 2 / 3, 0.5, 2 / 3, 1, 1]), rtol=1e-6)
    cfg = TrainConfig(model="yolov8-n", data=str(data), out=str(tmp_path / "run"), epochs=1, batch=2, crop=64,
                      iters=1, val_frames=1, input_size=[128, 128])
    assert cfg.to_dict()["input_size"] == [128, 128] and TrainConfig(**cfg.to_dict()) == cfg
    assert "input_size" not in dataclasses.replace(cfg, input_size=None).to_dict()  # older runs keep resuming
    train(cfg, progress=False)
    assert load_weights(tmp_path / "run" / "best.pt").cfg.input_size == (128, 128)  # inference resizes alike
