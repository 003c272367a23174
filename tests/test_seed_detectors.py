"""S1's YOLOX head, box decodes and grasp stage, S2's suction stage, S3's attention, S4's anchors,
matching, loss and training."""

import dataclasses
import math

import numpy as np
import pytest
import torch

from binpick.controllers.start_pose import make_scene
from binpick.detector.msgd.anchors import anchor_groups, cover_sides, match, matching_table, square_iou
from binpick.detector.msgd.config import MSGDConfig
from binpick.detector.msgd.loss import MSGDLoss, decode, encode
from binpick.detector.msgd.model import MSGD, flatten
from binpick.detector.yolo.config import ModelConfig
from binpick.detector.yolo.csam import ChannelSpatialAttention
from binpick.detector.yolo.loss import Targets
from binpick.detector.yolo.model import Detector, count_parameters
from binpick.detector.yolo.yolox import YOLOXLoss, decode_yolox

torch.set_num_threads(1)
MAPS_320 = [(40, 40), (20, 20), (10, 10), (5, 5), (3, 3)]


def test_csam_keeps_shapes_and_sits_on_the_finest_neck_output():
    torch.manual_seed(0)
    att = ChannelSpatialAttention(32)
    x = torch.rand(2, 32, 12, 16)
    y = att(x)
    assert y.shape == x.shape and not torch.allclose(x, y) and (y <= x + 1e-6).all()  # gates in (0, 1)
    plain, csam = (Detector(ModelConfig.from_name(n, num_classes=12)) for n in ("yolov8-n", "csam-yolov8-n"))
    assert count_parameters(csam) - count_parameters(plain) == count_parameters(ChannelSpatialAttention(64))
    assert [m.shape for m in csam(torch.rand(1, 3, 64, 64))] == [m.shape for m in plain(torch.rand(1, 3, 64, 64))]
    with pytest.raises(ValueError, match="odd kernel"):
        ChannelSpatialAttention(32, kernel=6)


def test_yolox_decodes_follow_s1_and_yolox():
    cells, strides = torch.tensor([[2.0, 3.0]]), torch.tensor([[8.0]])
    zero = torch.zeros(1, 1, 4)
    assert decode_yolox(zero, cells, strides, "plain")[0, 0].tolist() == [12.0, 20.0, 20.0, 28.0]  # centre 16, 24
    assert decode_yolox(zero, cells, strides, "shrink")[0, 0].tolist() == [16.0, 24.0, 24.0, 32.0]  # sigmoid 0.5
    t = torch.tensor([[[0.0, 0.0, math.log(2.0), 0.0]]])
    plain, shrink = decode_yolox(t, cells, strides, "plain")[0, 0], decode_yolox(t, cells, strides, "shrink")[0, 0]
    assert float(plain[2] - plain[0]) == pytest.approx(16.0)  # p e^t
    assert float(shrink[2] - shrink[0]) == pytest.approx(4.0)  # p e^-t (S1 eq. 3)
    big = torch.tensor([[[5.0, -5.0, 0.0, 0.0]]])
    centre = decode_yolox(big, cells, strides, "shrink")[0, 0, :2] + 4
    assert 16 <= centre[0] <= 24 and 24 <= centre[1] <= 32  # the shrink decode keeps the centre in its cell
    with pytest.raises(ValueError, match="valid: plain, shrink"):
        decode_yolox(zero, cells, strides, "wide")


@pytest.mark.parametrize("name", ["yolox-n", "yolox-shrink-n"])
def test_yolox_loss_falls_on_a_tiny_overfit_set(name):
    torch.manual_seed(0)
    cfg = ModelConfig.from_name(name, num_classes=3)
    model = Detector(cfg)
    loss_fn = YOLOXLoss(cfg.num_classes, cfg.strides, cfg.box_decode)
    x = torch.rand(2, 3, 96, 96)
    targets = Targets(labels=torch.tensor([[0, 1], [2, 0]]), valid=torch.tensor([[True, True], [True, False]]),
                      boxes=torch.tensor([[[10.0, 10, 40, 30], [50, 50, 85, 85]], [[5.0, 40, 45, 62], [0, 0, 0, 0]]]))
    opt = torch.optim.AdamW(model.parameters(), lr=2e-3)
    losses = []
    for _ in range(30):
        loss, parts = loss_fn(model(x), targets)
        losses.append(float(loss.detach()))
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert set(parts) == {"box", "obj", "cls"} and losses[-1] < 0.35 * losses[0]


@pytest.mark.parametrize("name", ["csam-yolov8-n", "yolox-shrink-n"])
def test_seed_yolo_variants_run_alike_in_onnx_runtime(name):
    from binpick.detector.yolo.infer import detect
    from binpick.detector.yolo.onnx_backend import OnnxDetector

    torch.manual_seed(0)
    model = Detector(ModelConfig.from_name(name, num_classes=2, class_ids=(9, 12))).eval()
    image = (np.random.default_rng(0).random((64, 96, 3)) * 255).astype(np.uint8)
    a, b = detect(model, image, conf=0.0), detect(OnnxDetector(model, threads=1), image, conf=0.0)
    assert len(a.scores) and np.allclose(a.scores, b.scores, atol=1e-3) and np.allclose(a.boxes, b.boxes, atol=1e-2)
    assert set(a.classes) <= {9, 12}


def test_anchor_sides_follow_s4():
    sides = MSGDConfig().anchor_sides
    assert [round(a) for a, _ in sides] == [28, 56, 112, 224, 373]  # A_1 alpha^log2(x_i / x_1)
    assert all(b == pytest.approx(1.414 * a) for a, b in sides)
    groups = anchor_groups(MAPS_320, (320, 320), MSGDConfig())
    assert len(groups.sides) == 2 * (1600 + 400 + 100 + 25 + 9)
    assert groups.centres[:3].tolist() == [[4.0, 4.0], [4.0, 4.0], [12.0, 4.0]]  # two sides per grid point


def test_square_iou_and_cover_boxes_known_answers():
    iou = square_iou(torch.tensor([[0.0, 0.0]]), torch.tensor([28.0]), torch.tensor([[4.0, 4.0]]), torch.tensor([20.0]))
    assert float(iou) == pytest.approx(400 / 784)  # a 20 px square inside a 28 px one
    rect = torch.tensor([[50.0, 50.0, 30.0, 10.0, 0.4]])
    assert float(cover_sides(rect)) == 30.0


def test_every_rectangle_gets_an_anchor_above_half_iou_through_its_cover_box():
    """S4 Table 1's claim, as a property: sides 20-400 px, aspect 1-4, any angle and position."""
    cfg = MSGDConfig()
    groups = anchor_groups(MAPS_320, (320, 320), cfg)
    rng = np.random.default_rng(0)
    n = 3000
    long = rng.uniform(20, 400, n)
    rects = torch.tensor(np.column_stack([rng.uniform(0, 320, (n, 2)), long, long / rng.uniform(1, 4, n),
                                          rng.uniform(0, np.pi, n)]), dtype=torch.float32)
    best = square_iou(groups.centres, groups.sides, rects[:, :2], cover_sides(rects)).amax(0)
    assert float(best.min()) > 0.5
    table = matching_table(rects[:12].numpy(), (320, 320), MAPS_320, cfg)
    assert table["cover box"][">0.5"] == 12 and table["cover box"]["mean_iou"] > table["original"]["mean_iou"]


def test_matching_marks_the_nearest_angle_and_every_angle_of_a_washer():
    cfg = MSGDConfig()
    groups = anchor_groups(MAPS_320, (320, 320), cfg)
    rect = torch.tensor([[100.0, 100.0, 30.0, 12.0, math.radians(62)]])  # nearest anchor angle: 60 deg
    m = match(groups, rect, cfg)
    assert m.foreground.any() and m.grasp.sum(1).max() == 1 and m.grasp[:, 2].sum() == m.grasp.sum()
    washer = torch.tensor([[100.0, 100.0, 30.0, 12.0, a] for a in np.radians([0, 60, 120])])
    assert set(torch.nonzero(match(groups, washer, cfg).grasp)[:, 1].tolist()) == {0, 2, 4}


def test_angle_and_box_encoding_round_trips():
    cfg = MSGDConfig()
    rects = torch.tensor([[103.0, 97.0, 40.0, 14.0, math.radians(170)], [10.0, 20.0, 25.0, 9.0, 0.1]])
    centres, sides = torch.tensor([[100.0, 100.0], [12.0, 20.0]]), torch.tensor([28.0, 39.6])
    theta_a = torch.tensor([0.0, 0.0])  # 170 deg is 10 deg from the 0 deg anchor
    t = encode(rects, centres, sides, theta_a, cfg)
    assert float(t[0, 4]) == pytest.approx(math.atan(-10 / 30) / cfg.beta)
    assert torch.allclose(decode(t, centres, sides, theta_a, cfg), rects, atol=1e-4)


@pytest.mark.parametrize("options", [{}, {"background": False, "top_down": False, "rgbd": False}])
def test_msgd_shapes_and_loss_fall_on_a_tiny_overfit_set(options):
    torch.manual_seed(0)
    cfg = MSGDConfig(**options)
    model = MSGD(cfg)
    x = torch.rand(2, 4 if cfg.rgbd else 3, 128, 128)
    maps = model(x)
    assert [tuple(m.shape[2:]) for m in maps] == [(16, 16), (8, 8), (4, 4), (2, 2), (1, 1)]
    bg, grasp, reg = flatten(maps, cfg)
    assert bg.shape == (2, 2 * 341) and grasp.shape == (2, 682, 6) and reg.shape == (2, 682, 6, 5)
    groups = anchor_groups([m.shape[2:] for m in maps], (128, 128), cfg)
    rects = [torch.tensor([[40.0, 40.0, 30.0, 12.0, 0.5], [90.0, 80.0, 60.0, 20.0, 2.0]]),
             torch.tensor([[64.0, 64.0, 26.0, 10.0, 1.2]])]
    loss_fn, opt = MSGDLoss(cfg), torch.optim.AdamW(model.parameters(), lr=2e-3)
    losses = []
    for _ in range(25):
        loss, parts = loss_fn(model(x), groups, rects)
        losses.append(float(loss.detach()))
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert ("background" in parts) == cfg.background and losses[-1] < 0.5 * losses[0]


def test_msgd_bad_input_and_config_errors():
    with pytest.raises(ValueError, match="t_b and t_g"):
        MSGDConfig(t_b=1.5)
    with pytest.raises(ValueError, match=r"\(B, 4, H, W\)"):
        MSGD(MSGDConfig())(torch.rand(1, 3, 64, 64))
    from binpick.detector.msgd.infer import predict

    with pytest.raises(ValueError, match="needs the frame's"):
        predict(MSGD(MSGDConfig()), np.zeros((64, 64, 3), np.uint8), None)


def test_msgd_trains_in_folds_and_resumes(tmp_path):
    from binpick.detector.msgd.data import folds
    from binpick.detector.msgd.train import MSGDTrainConfig, train_msgd
    from binpick.detector.weights_file import MSGD, load_weights
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.sim.config import SceneConfig

    data = tmp_path / "data"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=1, width=128, height=96), frames=10, seed=1),
             data, progress=False)
    train, test = folds([data], 5, 0, "image")
    assert test and not set(train) & set(test) and len(train) + len(test) == 10
    by_type = folds([data], 2, 1, "object")
    assert by_type[1] and not set(by_type[0]) & set(by_type[1])
    with pytest.raises(ValueError, match="unknown msgd option 'backgrund'"):
        MSGDTrainConfig(data=str(data), out="x", msgd={"backgrund": False})
    with pytest.raises(ValueError, match="valid: image, object"):
        MSGDTrainConfig(data=str(data), out="x", folds=5, split_by="scene")
    cfg = MSGDTrainConfig(data=str(data), out=str(tmp_path / "run"), epochs=1, iters=2, batch=2, crop=64, folds=5)
    first = train_msgd(cfg, progress=False)
    assert (tmp_path / "run" / "fold.json").exists() and load_weights(tmp_path / "run" / "best.pt", MSGD).cfg.rgbd
    with pytest.raises(ValueError, match="--resume"):
        train_msgd(cfg, progress=False)
    assert train_msgd(cfg, resume=True, progress=False)["history"] == first["history"]


def _detections(labels, scores):
    from binpick.detector.yolo.infer import Detections

    boxes = np.array([lab.box for lab in labels], np.float32)
    return Detections(boxes, np.array(scores, np.float32), np.array([lab.class_id for lab in labels]),
                      (boxes[:, :2] + boxes[:, 2:]) / 2, np.ones(len(labels), np.float32))


def test_s1_stage_repairs_the_centre_depth_and_reads_the_jaw_off_the_aspect_ratio(settled_scene):
    from binpick.detector.classical.aspect import aspect_ratio_angle
    from binpick.detector.yolo.proposer import aspect_grasps
    from binpick.sim.labels import ground_truth

    frame = settled_scene.observe()
    lab = next(lab for lab in ground_truth(settled_scene, frame, settled_scene.camera) if lab.box is not None)
    u, v = (int(round((lab.box[0] + lab.box[2]) / 2)), int(round((lab.box[1] + lab.box[3]) / 2)))
    holey = frame.depth.copy()
    holey[v - 2:v + 3, u - 2:u + 3] = 0.0  # the sensor lost the grasp centre
    (c,) = aspect_grasps(dataclasses.replace(frame, depth=holey), _detections([lab], [0.9]))
    assert c.depth_m == pytest.approx(float(frame.depth[v - 1:v + 2, u - 1:u + 2].min()), abs=0.003)
    assert c.angle == pytest.approx((aspect_ratio_angle(lab.box) + np.pi / 2) % np.pi)
    assert c.width_px >= min(lab.box[2] - lab.box[0], lab.box[3] - lab.box[1])


def test_s2_stage_picks_confident_bags_largest_mask_first():
    from binpick.detector.classical.box_segment import mask_iou
    from binpick.detector.yolo.proposer import suction_grasps
    from binpick.sim.config import SCENES
    from binpick.sim.labels import ground_truth

    scene = make_scene(dataclasses.replace(SCENES["bags-v0"], parts=3))
    try:
        scene.reset(0)
        frame = scene.observe()
        labels = [lab for lab in ground_truth(scene, frame, scene.camera) if lab.box is not None]
        scores = [0.95, 0.5, 0.9][:len(labels)]
        out = suction_grasps(frame, _detections(labels, scores))
    finally:
        scene.close()
    assert len(out) == sum(s > 0.8 for s in scores)  # S2: only boxes above 0.8
    areas = [int(c.mask.sum()) for c in out]
    assert areas == sorted(areas, reverse=True)
    for c in out:
        lab = next(lab for lab in labels if tuple(lab.box) == c.box)
        assert mask_iou(c.mask, frame.seg == lab.instance) > 0.5



def test_report_tables_of_the_seed_systems(tmp_path):
    """S3 Table 4 from bits-v0 trials (the oracle knows every class: detection 100%), S4's
    cross-validation table from fold runs."""
    from binpick.detector.msgd.train import MSGDTrainConfig, train_msgd
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.experiments.report import write_report
    from binpick.experiments.trials import TrialSpec, run_trials
    from binpick.sim.config import SCENES, SceneConfig

    run_trials(TrialSpec(scene="bits-v0", scene_config=SCENES["bits-v0"], proposer="oracle"), 4, tmp_path / "bits",
               progress=False)
    data = tmp_path / "data"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=1, width=128, height=96), frames=6, seed=2),
             data, progress=False)
    for k in (0, 1):
        train_msgd(MSGDTrainConfig(data=str(data), out=str(tmp_path / f"cv{k}"), epochs=1, iters=1, batch=2, crop=64,
                                   folds=2, fold=k), progress=False)
    text = write_report([tmp_path / "bits", tmp_path / "cv0", tmp_path / "cv1"], tmp_path / "rep")
    bits = text.split("(S3 Table 4)")[1].splitlines()[4]
    assert bits.startswith("| oracle | bits-v0 | 4 | 100.0 |")
    cv = text.split("(S4 Tables 2 and 5)")[1].splitlines()[4]
    assert cv.startswith("| msgd | data | image-wise | 1 epochs x 1 iters | 2 of 2 |")
    assert (tmp_path / "rep" / "bits.csv").is_file() and (tmp_path / "rep" / "cross_validation.csv").is_file()


@pytest.mark.parametrize("proposer, scene_id, seed", [("csam-yolo", "bits-v0", 2), ("yolox-shrink", "household-v0", 0),
                                                      ("yolox", "household-v0", 0), ("msgd", "bin-v0", 0),
                                                      ("bag-suction", "bags-v0", 0)])
def test_shipped_seed_proposers_find_a_part_in_their_scene(proposer, scene_id, seed):
    from binpick.detector.proposer import make_proposer, propose
    from binpick.sim.config import SCENES
    from binpick.sim.observation import capture

    scene = make_scene(SCENES[scene_id])
    try:
        scene.reset(seed)
        p = make_proposer(proposer)
        p.reset(0)
        obs, truth, _ = capture(scene)
        candidates = propose(p, obs, truth)
        labels = [lab for lab in truth.labels if lab.box is not None]
    finally:
        scene.close()
    assert candidates and p.label.startswith(proposer)
    best = candidates[0]
    assert any(lab.box[0] <= best.u <= lab.box[2] and lab.box[1] <= best.v <= lab.box[3] for lab in labels)
