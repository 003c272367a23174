"""`binpick measure ...`: the classical estimators measured against ground truth.

angles        PCA vs Canny principal-axis angle error at 45, 90, 135, 180 deg (S3 Fig. 6)
depth-repair  error on missing-depth pixels: read as 0, box-median fill, Telea repair (S1)
segmentation  IoU of the box-prompted depth + GrabCut masks against ground truth (S2)
"""

from __future__ import annotations

import cv2
import numpy as np

from binpick.controllers.start_pose import make_scene
from binpick.detector.classical.angle import canny_angle, foreground_mask, pca_angle
from binpick.detector.classical.box_segment import box_mask, mask_iou
from binpick.detector.classical.depth_repair import repair_depth
from binpick.detector.evaluation import angle_difference
from binpick.sim.config import SceneConfig
from binpick.sim.errors import ConfigError
from binpick.sim.labels import ground_truth

ANGLES_DEG = (45, 90, 135, 180)


def _padded(box, pad: int, shape) -> tuple[int, int, int, int]:
    H, W = shape
    x0, y0, x1, y1 = box
    return max(x0 - pad, 0), max(y0 - pad, 0), min(x1 + pad, W), min(y1 + pad, H)


def measure_angles(part_type: str = "screw_M5x20", repeats: int = 30, seed: int = 0) -> dict:
    """Image axis-angle error of PCA and Canny for a part laid at each test angle."""
    scene = make_scene(SceneConfig(parts=1, part_types=(part_type,)))
    rng = np.random.default_rng(seed)
    out = {"part_type": part_type, "repeats": repeats, "by_angle": {}}
    try:
        for deg in ANGLES_DEG:
            errs = {"pca": [], "canny": []}
            for _ in range(repeats):
                scene.build(int(rng.integers(2**31)))
                # Image +v is world -y, so an image angle theta is a world yaw of -theta.
                xy = scene.cell.pick_centre + rng.uniform(-0.08, 0.08, 2)
                scene.place_part(0, xy, -np.deg2rad(deg) + rng.normal(0, np.deg2rad(1.0)))
                scene.settle()
                frame = scene.observe()
                label = ground_truth(scene, frame, scene.camera)[0]
                truth = (label.angle + np.pi / 2) % np.pi  # the jaw goes across the axis
                box = _padded(label.box, 3, frame.shape)
                gray = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY)
                errs["pca"].append(np.degrees(angle_difference(pca_angle(foreground_mask(gray, box)), truth)))
                errs["canny"].append(np.degrees(angle_difference(canny_angle(gray, box), truth)))
            out["by_angle"][str(deg)] = {k: {"mae_deg": float(np.mean(v)), "max_deg": float(np.max(v))}
                                         for k, v in errs.items()}
    finally:
        scene.close()
    return out


def _scenes(frames: int, seed: int, parts: int):
    scene = make_scene(SceneConfig(parts=parts))
    try:
        for k in range(frames):
            scene.reset(int(np.random.SeedSequence([seed, k]).generate_state(1)[0]))
            frame = scene.observe()
            yield frame, [lab for lab in ground_truth(scene, frame, scene.camera) if lab.box is not None]
    finally:
        scene.close()


def measure_depth_repair(frames: int = 10, seed: int = 0, hole_fraction: float = 0.15) -> dict:
    """Knock out depth on part edges and random blobs in each box, then measure the error there."""
    rng = np.random.default_rng(seed)
    errs = {"as_zero": [], "box_median": [], "telea": []}
    for frame, labels in _scenes(frames, seed, parts=12):
        truth = frame.depth
        grad = cv2.morphologyEx(truth, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
        edges = grad > 0.002
        for lab in labels:
            x0, y0, x1, y1 = _padded(lab.box, 4, frame.shape)
            holes = np.zeros(truth.shape, bool)
            holes[y0:y1, x0:x1] = edges[y0:y1, x0:x1]
            for _ in range(3):  # blobs, as a stereo camera loses depth on specular spots
                cu, cv_ = rng.integers(x0, x1), rng.integers(y0, y1)
                r = max(1, int(np.sqrt(hole_fraction * (x1 - x0) * (y1 - y0) / (3 * np.pi))))
                cv2.circle(holes.view(np.uint8), (int(cu), int(cv_)), r, 1, -1)
            holes[:y0], holes[y1:], holes[:, :x0], holes[:, x1:] = False, False, False, False
            if not holes.any():
                continue
            holey = truth.copy()
            holey[holes] = 0.0
            box_valid = holey[y0:y1, x0:x1][holey[y0:y1, x0:x1] > 0]
            repaired = repair_depth(holey, (x0, y0, x1, y1))
            t = truth[holes]
            errs["as_zero"].append(np.abs(t).mean())
            errs["box_median"].append(np.abs(t - np.median(box_valid)).mean())
            errs["telea"].append(np.abs(t - repaired[holes]).mean())
    return {"frames": frames, "boxes": len(errs["telea"]),
            "hole_mae_mm": {k: 1000 * float(np.mean(v)) for k, v in errs.items()}}


def measure_segmentation(frames: int = 10, seed: int = 0) -> dict:
    """IoU of box-prompted masks against the ground-truth instance masks, by class."""
    ious: dict[str, list[float]] = {}
    for frame, labels in _scenes(frames, seed, parts=12):
        for lab in labels:
            box = _padded(lab.box, 2, frame.shape)
            pred = box_mask(frame.rgb, frame.depth, box)
            ious.setdefault(lab.class_name, []).append(mask_iou(pred, frame.seg == lab.instance))
    every = [v for vs in ious.values() for v in vs]
    return {"frames": frames, "parts": len(every), "mean_iou": float(np.mean(every)),
            "iou_by_class": {k: float(np.mean(v)) for k, v in sorted(ious.items())}}


def measure_anchor_matching(data, frames: int = 10, seed: int = 0) -> dict:
    """S4 Table 1 on a dataset's grasp rectangles (the first `frames` frames of every split, whole
    frames): the best IoU over S4's anchors of each rectangle, as itself and through its cover box."""
    from pathlib import Path

    import torch

    from binpick.detector import dataset
    from binpick.detector.msgd.anchors import matching_table
    from binpick.detector.msgd.config import MSGDConfig
    from binpick.detector.msgd.data import frame_rects
    from binpick.detector.msgd.model import MSGD

    if data is None:
        raise ConfigError("measure anchors needs --data DIR (a `binpick datagen` dataset)")
    root = Path(data)
    ids = [fid for split in dataset.read_splits(root).values() for fid in split][:frames]
    recs = [dataset.read_record(root, fid) for fid in ids]
    rects = np.concatenate([frame_rects(r) for r in recs]) if recs else np.zeros((0, 5))
    H, W = recs[0]["height"], recs[0]["width"]
    cfg = MSGDConfig()
    with torch.no_grad():
        maps = MSGD(cfg).eval()(torch.zeros(1, 4, -(-H // 32) * 32, -(-W // 32) * 32))
    shapes = [tuple(m.shape[2:]) for m in maps]
    return {"data": str(root), "frames": len(ids), "image": [H, W], "maps": shapes,
            "anchor_sides_px": [list(p) for p in cfg.anchor_sides],
            "rect_long_side_px": {q: float(np.percentile(rects[:, 2:4].max(1), q)) for q in (5, 50, 95)},
            **matching_table(rects, (-(-H // 32) * 32, -(-W // 32) * 32), shapes, cfg)}


MEASURES = {"angles": measure_angles, "depth-repair": measure_depth_repair, "segmentation": measure_segmentation,
            "anchors": measure_anchor_matching}
