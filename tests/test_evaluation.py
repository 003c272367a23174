import numpy as np
import pytest

from binpick.detector.dataset import coco_categories, rectangle_corners
from binpick.detector.evaluation import (
    angle_difference,
    coco_metrics,
    cornell_accuracy,
    cornell_match,
    operating_point,
    rect_iou,
)


def _gt(boxes, size=(640, 480)):
    W, H = size
    return {
        "images": [{"id": 1, "width": W, "height": H, "file_name": "a.png"}],
        "annotations": [{"id": i + 1, "image_id": 1, "category_id": c, "bbox": list(b), "area": b[2] * b[3],
                         "iscrowd": 0} for i, (b, c) in enumerate(boxes)],
        "categories": coco_categories(),
    }


def test_hand_made_boxes_give_the_known_ap():
    gt = _gt([((10, 10, 20, 20), 1), ((100, 100, 20, 20), 1)])
    perfect = [{"image_id": 1, "category_id": 1, "bbox": [10, 10, 20, 20], "score": 0.9},
               {"image_id": 1, "category_id": 1, "bbox": [100, 100, 20, 20], "score": 0.8}]
    m = coco_metrics(gt, perfect)
    assert m["map50"] == pytest.approx(1.0) and m["map50_95"] == pytest.approx(1.0)
    assert m["ap_small"] == pytest.approx(1.0) and m["ap_rho_small"] == pytest.approx(1.0)
    # One of two found, ranked first, plus a false positive ranked second: AP50 = 0.5 (101-point).
    half = [perfect[0], {"image_id": 1, "category_id": 1, "bbox": [300, 300, 20, 20], "score": 0.5}]
    m = coco_metrics(gt, half)
    assert m["map50"] == pytest.approx(0.5, abs=0.01)
    assert m["recall_small"] == pytest.approx(0.5)
    # A box shifted by half its width has IoU 1/3: no match at 0.5.
    shifted = [{"image_id": 1, "category_id": 1, "bbox": [20, 10, 20, 20], "score": 0.9}]
    assert coco_metrics(_gt([((10, 10, 20, 20), 1)]), shifted)["map50"] == pytest.approx(0.0)


def test_operating_point_counts_hand_made_matches():
    gt = _gt([((10, 10, 20, 20), 1), ((100, 100, 20, 20), 1), ((200, 200, 20, 20), 2)])
    dets = [{"image_id": 1, "category_id": 1, "bbox": [10, 10, 20, 20], "score": 0.9},  # exact
            {"image_id": 1, "category_id": 1, "bbox": [12, 10, 20, 20], "score": 0.8},  # duplicate: false
            {"image_id": 1, "category_id": 1, "bbox": [200, 200, 20, 20], "score": 0.7},  # wrong class: false
            {"image_id": 1, "category_id": 1, "bbox": [105, 100, 20, 20], "score": 0.6}]  # IoU 15/25 = 0.6
    m = operating_point(gt, dets)
    assert (m["boxes"], m["false_boxes"]) == (4, 2)
    assert m["precision"] == pytest.approx(0.5) and m["recall"] == pytest.approx(2 / 3)
    assert m["f1"] == pytest.approx(2 * 0.5 * (2 / 3) / (0.5 + 2 / 3))
    assert m["mean_iou"] == pytest.approx((1.0 + 0.6) / 2) and m["area_ratio"] == pytest.approx(1.0)
    assert m["frames_exact"] == 0.0
    assert operating_point(gt, [dets[0], dets[3], {**dets[2], "category_id": 2}])["frames_exact"] == 1.0


def test_faster_coco_eval_agrees_with_pycocotools():
    pytest.importorskip("pycocotools")
    import contextlib
    import io

    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    rng = np.random.default_rng(0)
    boxes = [((float(x), float(y), float(w), float(h)), int(c)) for x, y, w, h, c in
             zip(rng.uniform(0, 500, 30), rng.uniform(0, 400, 30), rng.uniform(5, 60, 30), rng.uniform(5, 60, 30),
                 rng.integers(1, 4, 30), strict=True)]
    gt = _gt(boxes)
    dets = []
    for (x, y, w, h), c in boxes[:24]:
        j = rng.normal(0, 3, 4)
        dets.append({"image_id": 1, "category_id": c, "bbox": [x + j[0], y + j[1], w + j[2], h + j[3]],
                     "score": float(rng.uniform(0.3, 1))})
    dets.append({"image_id": 1, "category_id": 1, "bbox": [5, 5, 30, 30], "score": 0.95})
    ours = coco_metrics(gt, dets)
    with contextlib.redirect_stdout(io.StringIO()):
        c = COCO()
        c.dataset = gt
        c.createIndex()
        ev = COCOeval(c, c.loadRes(dets), "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    assert ours["map50_95"] == pytest.approx(ev.stats[0], abs=1e-6)
    assert ours["map50"] == pytest.approx(ev.stats[1], abs=1e-6)
    assert ours["ap_small"] == pytest.approx(ev.stats[3], abs=1e-6)


def test_rotated_rectangle_iou_is_exact():
    a = rectangle_corners((0, 0), 0.0, 4, 2)
    b = rectangle_corners((1, 0), 0.0, 4, 2)
    assert rect_iou(a, b) == pytest.approx(6 / 10)
    c = rectangle_corners((0, 0), np.pi / 2, 4, 2)  # a cross: intersection 2x2
    assert rect_iou(a, c) == pytest.approx(4 / 12)


def test_cornell_criterion_and_sweeps():
    gt = [rectangle_corners((50, 50), np.deg2rad(10), 40, 14)]
    assert cornell_match(rectangle_corners((52, 50), np.deg2rad(35), 40, 14), gt)  # 25 deg off, overlapping
    assert not cornell_match(rectangle_corners((50, 50), np.deg2rad(45), 40, 14), gt)  # 35 deg off
    assert not cornell_match(rectangle_corners((90, 50), np.deg2rad(10), 40, 14), gt)  # no overlap
    assert angle_difference(np.deg2rad(175), np.deg2rad(5)) == pytest.approx(np.deg2rad(10))
    acc = cornell_accuracy([rectangle_corners((52, 50), np.deg2rad(35), 40, 14), None], [gt, gt])
    assert acc["cornell_accuracy"] == 0.5
    assert acc["by_angle"]["15"] == 0.0 and acc["by_angle"]["30"] == 0.5


def test_ignore_regions_are_neither_hits_nor_false_boxes():
    gt = _gt([((10, 10, 20, 20), 1), ((100, 100, 20, 20), 1)])
    gt["annotations"][1].update(iscrowd=1, ignore=1)  # a part under 35% visible
    on_both = [{"image_id": 1, "category_id": 1, "bbox": [10, 10, 20, 20], "score": 0.9},
               {"image_id": 1, "category_id": 1, "bbox": [101, 101, 18, 18], "score": 0.95}]
    m = operating_point(gt, on_both)
    assert (m["boxes"], m["false_boxes"], m["recall"], m["precision"]) == (1, 0, 1.0, 1.0)
    assert coco_metrics(gt, on_both)["map50"] == pytest.approx(1.0)  # the higher-scored box on it costs nothing
    assert coco_metrics(gt, on_both[:1])["map50"] == pytest.approx(1.0)  # and no one misses it
    gt["annotations"][1].update(iscrowd=0, ignore=0)
    assert coco_metrics(gt, on_both[:1])["map50"] == pytest.approx(0.5, abs=0.01)  # counted, it is missed


def test_recall_small_counts_instances_not_classes():
    """Three small parts of class 1, one of class 2; found: two of class 1 and the one of class 2.  Per
    instance 3/4; averaged over classes it would be (2/3 + 1) / 2."""
    boxes = [((10, 10, 20, 20), 1), ((100, 100, 20, 20), 1), ((200, 10, 20, 20), 1), ((300, 300, 20, 20), 2)]
    dets = [{"image_id": 1, "category_id": c, "bbox": list(b), "score": 0.9} for b, c in boxes[1:]]
    assert coco_metrics(_gt(boxes), dets)["recall_small"] == pytest.approx(0.75)


def _frames(n: int, found: int):
    """n frames of one 20 px box each; the first `found` frames have it detected, the rest a false box."""
    gt = {"images": [{"id": k + 1, "width": 640, "height": 480, "file_name": f"{k}.png"} for k in range(n)],
          "annotations": [{"id": k + 1, "image_id": k + 1, "category_id": 1, "bbox": [10, 10, 20, 20], "area": 400,
                           "iscrowd": 0} for k in range(n)], "categories": coco_categories()}
    dets = [{"image_id": k + 1, "category_id": 1, "bbox": [10, 10, 20, 20] if k < found else [300, 300, 20, 20],
             "score": 0.9 - 0.01 * k} for k in range(n)]
    return gt, dets


def test_bootstrap_intervals_over_frames():
    from binpick.detector.evaluation import bootstrap_intervals

    gt, dets = _frames(10, 10)
    assert bootstrap_intervals(gt, dets, draws=20) == {k: [1.0, 1.0] for k in ("map50", "map50_95", "ap_small")}
    gt, dets = _frames(12, 6)  # half the frames missed: the interval spans the point estimate, seeded
    point = coco_metrics(gt, dets)["map50"]
    ci = bootstrap_intervals(gt, dets, draws=60, seed=3)
    assert ci["map50"][0] < point < ci["map50"][1] and ci["map50"][1] - ci["map50"][0] > 0.1
    assert bootstrap_intervals(gt, dets, draws=60, seed=3) == ci
    assert bootstrap_intervals(*_frames(1, 1)) == {}


def test_bootstrap_of_the_operating_point_over_frames():
    from binpick.detector.evaluation import bootstrap_operating_point, operating_point

    gt, dets = _frames(10, 10)  # all found, no false box: every draw the same
    ci = bootstrap_operating_point(gt, dets, draws=50)
    assert ci == {k: [1.0, 1.0] for k in ("precision", "recall", "f1", "mean_iou", "area_ratio", "frames_exact")}
    gt, dets = _frames(40, 20)  # half the frames: a false box and a miss
    point = operating_point(gt, dets)
    ci = bootstrap_operating_point(gt, dets, draws=400, seed=1)
    for key in ("precision", "recall", "f1", "frames_exact"):
        assert ci[key][0] < point[key] < ci[key][1], key
    assert 0.30 < ci["frames_exact"][0] and ci["frames_exact"][1] < 0.70  # about 0.5 +- 2 sqrt(0.25 / 40)
    assert ci["area_ratio"] == [1.0, 1.0]  # every match is exact
    assert bootstrap_operating_point(gt, dets, draws=400, seed=1) == ci
    assert bootstrap_operating_point(*_frames(1, 1)) == {}
