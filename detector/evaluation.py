"""Detector-independent evaluation: COCO AP (faster-coco-eval), small-object AP and recall,
Cornell grasp-rectangle accuracy (exact polygon IoU with shapely), grasp-centre error.

Definitions (docs/DESIGN.md): mAP is computed as the field computes it, over every detection a
detector scores above 0.001, at most 300 per image, boxes unrounded; counts at the detector's own
operating threshold are separate (`operating_point`).  Parts under 35% visible are ignore regions
(COCO `iscrowd`): a detection on one is neither a hit nor a false box, and no one misses them.
AP_small is COCO's (mask area < 32^2 px); AP_rho is AP over parts whose visible box has
rho = w*h/(H*W) < 0.01 (S0 eq. 1); recall_small is the share of those parts (instances, pooled over
classes) that a detection of their class covers at IoU >= 0.5.  AP by size bins the truth by
sqrt(mask area): 8, 16, 32, 64 px.
"""

from __future__ import annotations

import contextlib
import copy
import io
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Polygon

from binpick.detector.candidates import MAX_DETECTIONS
from binpick.sim.errors import ConfigError
from binpick.sim.labels import SMALL_AREA_RATIO

SIZE_BINS_PX = (8, 16, 32, 64)
CORNELL_ANGLE_DEG = 30.0
CORNELL_IOU = 0.25


def _run_coco(gt: dict, dets: list[dict], area_ranges: list[list[float]], labels: list[str]):
    from faster_coco_eval import COCO, COCOeval_faster

    with contextlib.redirect_stdout(io.StringIO()):
        coco_gt = COCO(copy.deepcopy(gt))
        coco_dt = coco_gt.loadRes(copy.deepcopy(dets))
        ev = COCOeval_faster(coco_gt, coco_dt, "bbox", print_function=lambda *a: None)
        ev.params.areaRng = area_ranges
        ev.params.areaRngLbl = labels
        ev.params.maxDets = [1, 10, MAX_DETECTIONS]
        ev.evaluate()
        ev.accumulate()
    return ev


def _ap(precision: np.ndarray) -> float:
    """Mean of valid precision entries (-1 marks categories or ranges without ground truth)."""
    valid = precision[precision > -1]
    return float(valid.mean()) if valid.size else float("nan")


def coco_metrics(gt: dict, detections: list[dict]) -> dict:
    """COCO box metrics of detections [{image_id, category_id, bbox [x, y, w, h], score}]."""
    if not gt["annotations"]:
        raise ConfigError("the ground truth has no annotations to evaluate against")
    if not detections:
        zero = {"map50": 0.0, "map50_95": 0.0, "ap_small": 0.0, "ap_rho_small": 0.0, "recall_small": 0.0,
                "recall50": 0.0, "ap_by_size": {}, "pr_curve": {}}
        return zero
    big = 1e10
    ev = _run_coco(gt, detections, [[0, big], [0, 32**2]], ["all", "small"])
    P, R = ev.eval["precision"], ev.eval["recall"]  # P: [T, R, K, A, M], R: [T, K, A, M]
    m = len(ev.params.maxDets) - 1
    # Small by rho: redo with each annotation's area set to its box area (as COCO sets the
    # detections'), range box area < 0.01 * H * W.
    sizes = {(im["width"], im["height"]) for im in gt["images"]}
    if len(sizes) != 1:
        raise ConfigError(f"rho needs one image size per dataset, found {sorted(sizes)}")
    (width, height), = sizes
    gt_box = copy.deepcopy(gt)
    for a in gt_box["annotations"]:
        a["area"] = a["bbox"][2] * a["bbox"][3]
    ev_rho = _run_coco(gt_box, detections, [[0, big], [0, SMALL_AREA_RATIO * width * height]], ["all", "rho_small"])
    # AP by size bin, sqrt(area) in px.
    edges = (0, *SIZE_BINS_PX, 1e5)
    ranges = [[edges[i] ** 2, edges[i + 1] ** 2] for i in range(len(edges) - 1)]
    names = [f"{edges[i]:g}-{edges[i + 1]:g}" if i < len(edges) - 2 else f">{edges[i]:g}" for i in range(len(ranges))]
    ev_size = _run_coco(gt, detections, ranges, names)
    counts = np.histogram([np.sqrt(a["area"]) for a in gt["annotations"] if not a.get("iscrowd")], bins=edges)[0]
    by_size = {n: {"ap50": _ap(ev_size.eval["precision"][0, :, :, i, m]),
                   "ap50_95": _ap(ev_size.eval["precision"][:, :, :, i, m]), "count": int(c)}
               for i, (n, c) in enumerate(zip(names, counts, strict=True))}
    cats = {c["id"]: c["name"] for c in gt["categories"]}
    pr = {}
    for k, cat_id in enumerate(ev.params.catIds):
        curve = P[0, :, k, 0, m]
        if (curve > -1).any():
            pr[cats[cat_id]] = {"recall": ev.params.recThrs.tolist(),
                                "precision": np.where(curve > -1, curve, 0).tolist()}
    small = [a for a in gt["annotations"] if not a.get("iscrowd")
             and a["bbox"][2] * a["bbox"][3] < SMALL_AREA_RATIO * width * height]
    found = _match(gt, detections, 0.5).found
    return {
        "map50": _ap(P[0, :, :, 0, m]),
        "map50_95": _ap(P[:, :, :, 0, m]),
        "ap_small": _ap(P[:, :, :, 1, m]),
        "ap_rho_small": _ap(ev_rho.eval["precision"][:, :, :, 1, len(ev_rho.params.maxDets) - 1]),
        "recall_small": float(np.mean([a["id"] in found for a in small])) if small else float("nan"),
        "recall50": float(R[0, :, 0, m][R[0, :, 0, m] > -1].mean()),
        "ap_by_size": by_size,
        "pr_curve": pr,
    }


BOOTSTRAP_DRAWS = 100


def bootstrap_intervals(gt: dict, detections: list[dict], draws: int = BOOTSTRAP_DRAWS, seed: int = 0) -> dict:
    """95% percentile-bootstrap intervals over frames of mAP50, mAP50-95 and AP_small: the split's frames
    drawn again with replacement `draws` times (seeded), each draw evaluated whole (a frame drawn twice
    counts twice).  Returns metric -> [low, high]; {} with fewer than 2 frames."""
    images = gt["images"]
    if len(images) < 2 or draws <= 0:
        return {}
    anns_of, dets_of = {}, {}
    for a in gt["annotations"]:
        anns_of.setdefault(a["image_id"], []).append(a)
    for d in detections:
        dets_of.setdefault(d["image_id"], []).append(d)
    rng = np.random.default_rng([seed, 0xB007])
    values = {"map50": [], "map50_95": [], "ap_small": []}
    for _ in range(draws):
        pick = rng.integers(0, len(images), len(images))
        draw_gt = {"images": [], "annotations": [], "categories": gt["categories"]}
        draw_dets = []
        for new_id, k in enumerate(pick, start=1):
            old = images[k]["id"]
            draw_gt["images"].append({**images[k], "id": new_id})
            draw_gt["annotations"] += [{**a, "id": len(draw_gt["annotations"]) + j + 1, "image_id": new_id}
                                       for j, a in enumerate(anns_of.get(old, []))]
            draw_dets += [{**d, "image_id": new_id} for d in dets_of.get(old, [])]
        if not draw_gt["annotations"] or not draw_dets:
            continue
        ev = _run_coco(draw_gt, draw_dets, [[0, 1e10], [0, 32**2]], ["all", "small"])
        P, m = ev.eval["precision"], len(ev.params.maxDets) - 1
        for key, v in (("map50", _ap(P[0, :, :, 0, m])), ("map50_95", _ap(P[:, :, :, 0, m])),
                       ("ap_small", _ap(P[:, :, :, 1, m]))):
            if np.isfinite(v):
                values[key].append(v)
    return {k: [float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))] for k, v in values.items() if v}


@dataclass
class Matching:
    """found: ids of the matched truths.  exact: per image, every truth found and no false box.
    false_boxes: per image, detections neither matched nor on an ignore region.  truths: per image, its
    truths (ignore regions aside).  ious, area_ratios: of each match (the detection's box area over its
    truth's); match_image: the image index of each match."""

    found: set[int] = field(default_factory=set)
    exact: list[bool] = field(default_factory=list)
    false_boxes: list[int] = field(default_factory=list)
    truths: list[int] = field(default_factory=list)
    ious: list[float] = field(default_factory=list)
    area_ratios: list[float] = field(default_factory=list)
    match_image: list[int] = field(default_factory=list)


def _match(gt: dict, detections: list[dict], iou: float) -> Matching:
    """Greedy matching per image and class, detections by score (at most MAX_DETECTIONS per image): each takes
    the unmatched truth it overlaps most at IoU >= `iou`; one that overlaps an ignore region (iscrowd, IoU
    as COCO takes it: intersection over the detection's area) instead is set aside."""
    gt_by, det_by = {}, {}
    for a in gt["annotations"]:
        gt_by.setdefault(a["image_id"], []).append(a)
    for d in detections:
        det_by.setdefault(d["image_id"], []).append(d)
    out = Matching()
    for image_index, im in enumerate(gt["images"]):
        here = gt_by.get(im["id"], [])
        truths, ignores = [a for a in here if not a.get("iscrowd")], [a for a in here if a.get("iscrowd")]
        dets = sorted(det_by.get(im["id"], []), key=lambda d: -d["score"])[:MAX_DETECTIONS]
        used = [False] * len(truths)
        fp_here = 0
        for d in dets:
            box = _xyxy(d["bbox"])
            best, best_iou = -1, iou
            for k, a in enumerate(truths):
                if used[k] or a["category_id"] != d["category_id"]:
                    continue
                o = box_iou(box, _xyxy(a["bbox"]))
                if o >= best_iou:
                    best, best_iou = k, o
            if best >= 0:
                used[best] = True
                out.found.add(truths[best]["id"])
                out.ious.append(best_iou)
                truth_area = truths[best]["bbox"][2] * truths[best]["bbox"][3]
                out.area_ratios.append(d["bbox"][2] * d["bbox"][3] / max(truth_area, 1e-9))
                out.match_image.append(image_index)
            elif not any(_covered(box, _xyxy(a["bbox"])) >= iou for a in ignores):
                fp_here += 1
        out.false_boxes.append(fp_here)
        out.truths.append(len(truths))
        out.exact.append(all(used) and fp_here == 0)
    return out


def bootstrap_operating_point(gt: dict, detections: list[dict], iou: float = 0.5, draws: int = 1000,
                              seed: int = 0) -> dict:
    """95% percentile-bootstrap intervals over frames of the counts at the detector's own threshold
    (operating_point's precision, recall, f1, mean_iou, area_ratio, frames_exact): the frames drawn again
    with replacement (seeded), each frame's matches as matched once.  Returns metric -> [low, high]; {} with
    fewer than 2 frames."""
    n = len(gt["images"])
    if n < 2 or draws <= 0:
        return {}
    m = _match(gt, detections, iou)
    where = np.asarray(m.match_image, dtype=int)
    tp = np.bincount(where, minlength=n).astype(float)
    iou_sum = np.bincount(where, weights=np.asarray(m.ious, float), minlength=n)
    ratio_sum = np.bincount(where, weights=np.asarray(m.area_ratios, float), minlength=n)
    fp, truths, exact = (np.asarray(x, float) for x in (m.false_boxes, m.truths, m.exact))
    rng = np.random.default_rng([seed, 0x0B0])
    picks = rng.integers(0, n, (draws, n))
    TP, FP, T = tp[picks].sum(1), fp[picks].sum(1), truths[picks].sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        P, R = np.where(TP + FP > 0, TP / (TP + FP), 0.0), TP / T
        values = {"precision": P, "recall": R, "f1": np.where(P + R > 0, 2 * P * R / (P + R), 0.0),
                  "mean_iou": iou_sum[picks].sum(1) / TP, "area_ratio": ratio_sum[picks].sum(1) / TP,
                  "frames_exact": exact[picks].mean(1)}
    out = {}
    for key, v in values.items():
        v = v[np.isfinite(v)]
        if v.size:
            out[key] = [float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))]
    return out


def operating_point(gt: dict, detections: list[dict], iou: float = 0.5) -> dict:
    """Counts at the detector's own threshold (every detection given counts), as S1-S3 report them.

    Matching as `_match` (ignore regions set aside).  Returns precision, recall, F1, the mean IoU of the
    true positives, the number of boxes and of false boxes (S1 Table II), `area_ratio`: the mean area of
    a true positive over its ground truth's (S1's claim of smaller boxes), and `frames_exact`: the share
    of images whose every part is found once with no false box (S2's detection success per round)."""
    m = _match(gt, detections, iou)
    tp, fp = len(m.found), sum(m.false_boxes)
    n_gt = sum(not a.get("iscrowd") for a in gt["annotations"])
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / n_gt if n_gt else float("nan")
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return {"precision": precision, "recall": recall, "f1": f1,
            "mean_iou": float(np.mean(m.ious)) if m.ious else 0.0,
            "area_ratio": float(np.mean(m.area_ratios)) if m.area_ratios else float("nan"), "boxes": tp + fp,
            "false_boxes": fp, "frames_exact": float(np.mean(m.exact)) if m.exact else float("nan")}


def _xyxy(bbox) -> tuple[float, float, float, float]:
    x, y, w, h = bbox
    return x, y, x + w, y + h


def rect_polygon(corners: np.ndarray) -> Polygon:
    return Polygon([tuple(p) for p in np.asarray(corners, dtype=float)])


def rect_angle(corners: np.ndarray) -> float:
    """Angle (rad, in [0, pi)) of a rectangle's first edge (the jaw direction)."""
    c = np.asarray(corners, dtype=float)
    d = c[1] - c[0]
    return float(np.arctan2(d[1], d[0]) % np.pi)


def angle_difference(a: float, b: float) -> float:
    """Smallest difference of two undirected angles (rad, period pi)."""
    d = abs(a - b) % np.pi
    return float(min(d, np.pi - d))


def rect_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Exact Jaccard index of two rotated rectangles (polygon intersection, not pixels)."""
    pa, pb = rect_polygon(a), rect_polygon(b)
    inter = pa.intersection(pb).area
    union = pa.area + pb.area - inter
    return float(inter / union) if union > 0 else 0.0


def cornell_match(pred: np.ndarray, gts: list[np.ndarray], angle_deg: float = CORNELL_ANGLE_DEG,
                  iou: float = CORNELL_IOU) -> bool:
    """Cornell criterion: some ground-truth rectangle within `angle_deg` and with Jaccard > `iou`."""
    a = rect_angle(pred)
    return any(angle_difference(a, rect_angle(g)) <= np.deg2rad(angle_deg) and rect_iou(pred, g) > iou for g in gts)


def cornell_accuracy(top_preds: list[np.ndarray | None], gts: list[list[np.ndarray]],
                     angles_deg=(15, 20, 25, 30), ious=(0.20, 0.25, 0.30, 0.35)) -> dict:
    """Top-1 rectangle accuracy per image, at the standard threshold and over S4's sweeps."""
    def acc(angle: float, thr: float) -> float:
        hits = [p is not None and cornell_match(p, g, angle, thr) for p, g in zip(top_preds, gts, strict=True)]
        return float(np.mean(hits)) if hits else float("nan")

    return {
        "cornell_accuracy": acc(CORNELL_ANGLE_DEG, CORNELL_IOU),
        "by_angle": {f"{a:g}": acc(a, CORNELL_IOU) for a in angles_deg},
        "by_iou": {f"{t:.2f}": acc(CORNELL_ANGLE_DEG, t) for t in ious},
    }


def _covered(det, region) -> float:
    """Share of a detection's box (x0, y0, x1, y1) inside an ignore region's box (COCO's crowd IoU)."""
    ix = max(0.0, min(det[2], region[2]) - max(det[0], region[0]))
    iy = max(0.0, min(det[3], region[3]) - max(det[1], region[1]))
    area = (det[2] - det[0]) * (det[3] - det[1])
    return ix * iy / area if area > 0 else 0.0


def box_iou(a, b) -> float:
    """IoU of two (x0, y0, x1, y1) boxes."""
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0
