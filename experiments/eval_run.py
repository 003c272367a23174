"""`binpick eval`: run any proposer over a dataset split and measure detection and grasp quality."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from binpick.detector import dataset, evaluation, plots
from binpick.detector.proposer import describe, make_proposer, propose
from binpick.experiments import pictures
from binpick.experiments.overlap import warn_overlap
from binpick.sim.cells.base import TOP_CAMERA
from binpick.sim.files import read_json, write_json_atomic, write_text_atomic
from binpick.sim.observation import Truth, observation_of

EXAMPLES = 4  # frames drawn with their proposals in examples.png


def _candidate_rect(c, frame) -> np.ndarray:
    """The rectangle a candidate means, as the executor performs it (metres to px at its depth)."""
    H, W = frame.shape
    u, v = int(np.clip(round(c.u), 0, W - 1)), int(np.clip(round(c.v), 0, H - 1))
    depth = float(frame.depth[v, u]) if frame.depth[v, u] > 0 else float(np.median(frame.depth[frame.depth > 0]))
    return dataset.executed_rectangle((c.u, c.v), c.angle, c.width_px, frame.K[0, 0] / depth)


def _detection(image_id: int, box, score: float, class_id: int) -> dict:
    """A COCO result entry (category id = class id + 1), the box unrounded."""
    x0, y0, x1, y1 = (float(b) for b in box)
    return {"image_id": image_id, "category_id": int(class_id) + 1, "bbox": [x0, y0, x1 - x0, y1 - y0],
            "score": float(score)}


def _ground_truth(root: Path, split: str, ids: list[str]) -> tuple[dict, dict, dict]:
    """The split's COCO file (checked against splits.json), its image id of every frame, and the grasp
    rectangles of every image."""
    coco_path = root / "coco" / f"{split}.json"
    gt = read_json(coco_path, "a COCO file", hint="; rerun datagen with --resume")
    if not all(isinstance(gt.get(k), list) for k in ("images", "annotations", "categories")):
        raise dataset.DatasetError(f"{coco_path} is not a COCO file (it needs images, annotations and categories); "
                                   "rerun datagen with --resume")
    image_of = {im["frame"]: im["id"] for im in gt["images"]}
    if set(image_of) != set(ids):
        raise dataset.DatasetError(f"{coco_path} does not match splits.json (labels and images disagree)")
    rects_of = {}
    for a in gt["annotations"]:
        rects_of.setdefault(a["image_id"], []).extend(np.array(r) for r in a.get("grasp_rects", ()))
    return gt, image_of, rects_of


@dataclass
class _Collected:
    """What the frames of a split gave: detections (every box above the detector's floor), detections at the
    proposer's own threshold, latencies ms, the top candidate's rectangle and the labeled rectangles of every
    frame, centre errors px / mm of matched boxes (and px by the matched part's type), example pictures, and
    whether any candidate had a box."""

    detections: list = field(default_factory=list)
    at_threshold: list = field(default_factory=list)
    latencies: list = field(default_factory=list)
    top_rects: list = field(default_factory=list)
    gt_rects: list = field(default_factory=list)
    err_px: list = field(default_factory=list)
    err_mm: list = field(default_factory=list)
    err_px_by_type: dict = field(default_factory=dict)
    examples: list = field(default_factory=list)
    boxed: bool = False


def evaluate(proposer_name: str, root: Path, split: str, out: Path, proposer_args: dict | None = None) -> dict:
    """Run a proposer over a dataset split; write metrics.json, metrics.md, examples.png and the plots to out."""
    ids = dataset.split_ids(root, split)
    if not ids:
        raise dataset.DatasetError(f"split {split!r} of {root} has no frames")
    gt, image_of, rects_of = _ground_truth(root, split, ids)
    proposer = make_proposer(proposer_name, **(proposer_args or {}))
    overlap = warn_overlap(proposer_name, proposer, dataset.training_record([(root, fid) for fid in ids])[0]["scenes"])
    out.mkdir(parents=True, exist_ok=True)
    c = _collect(proposer, root, ids, image_of, rects_of)
    if c.boxed:
        boxes = c.detections if hasattr(proposer, "detect") else c.at_threshold
        metrics = evaluation.coco_metrics(gt, boxes)
        metrics["ci95"] = evaluation.bootstrap_intervals(gt, boxes)
        metrics["at_threshold"] = evaluation.operating_point(gt, c.at_threshold)
        metrics["at_threshold_ci95"] = evaluation.bootstrap_operating_point(gt, c.at_threshold)
    else:  # a proposer without boxes (S4's rectangles): no detection metrics, not zeros
        metrics = {k: None for k in ("map50", "map50_95", "ap_small", "ap_rho_small", "recall_small", "recall50",
                                     "at_threshold")}
        metrics.update(ap_by_size={}, pr_curve={})
    metrics.update(evaluation.cornell_accuracy(c.top_rects, c.gt_rects))
    lat = np.asarray(c.latencies)
    metrics.update(
        proposer=proposer_name, **describe(proposer), data=str(root), split=split, frames=len(ids),
        detections=len(c.detections), detections_at_threshold=len(c.at_threshold), overlap_warning=overlap,
        center_error_px=float(np.mean(c.err_px)) if c.err_px else None,
        center_error_px_median=float(np.median(c.err_px)) if c.err_px else None,
        center_error_mm=float(np.mean(c.err_mm)) if c.err_mm else None,
        center_error_px_by_type={t: {"mean": float(np.mean(e)), "median": float(np.median(e)), "matched": len(e)}
                                 for t, e in sorted(c.err_px_by_type.items())},
        latency_ms=float(lat.mean()), latency_ms_p95=float(np.percentile(lat, 95)),
    )
    net = getattr(proposer, "net", None)
    if net is not None:  # a learned proposer: its network's size and batch-1 CPU latency
        from binpick.detector.yolo.profile import profile

        H, W = dataset.load_frame(root, ids[0]).shape
        metrics["network"] = profile(net, H, W, backend=getattr(proposer, "backend", "torch"))
    title = f"{proposer_name} on {root.name}/{split}"
    titles = [f"{proposer_name}, frame {fid}" for fid in ids[:len(c.examples)]]
    pictures.write_png(out / "examples.png", pictures.contact_sheet(c.examples, titles,
                                                                  legend=pictures.PROPOSALS_LEGEND))
    plots.pr_curves(metrics["pr_curve"], out / "pr_curve.png", title)
    plots.ap_by_size(metrics["ap_by_size"], out / "ap_by_size.png", title)
    write_json_atomic(out / "metrics.json", metrics)
    table = format_metrics(metrics)
    write_text_atomic(out / "metrics.md", table)
    metrics["table"] = table
    return metrics


def _collect(proposer, root: Path, ids: list[str], image_of: dict, rects_of: dict) -> _Collected:
    """Every frame of the split through the proposer, each as an Observation (its truth stays here)."""
    c = _Collected()
    for fid in ids:
        rec = dataset.read_record(root, fid)
        frame = dataset.load_frame(root, fid, rec)
        obs = observation_of(frame, rec.get("camera") or TOP_CAMERA)
        truth = Truth(seg=frame.seg, labels=frame.labels, K=frame.K, T_world_camera=frame.T_world_camera)
        t0 = time.perf_counter()
        candidates = propose(proposer, obs, truth)
        c.latencies.append(1000 * (time.perf_counter() - t0))
        image_id = image_of[fid]
        for cand in candidates:
            if cand.box is not None:
                c.boxed = True
                c.at_threshold.append(_detection(image_id, cand.box,
                                                 cand.score if cand.confidence is None else cand.confidence,
                                                 cand.class_id))
                match = max(frame.labels, key=lambda lab: evaluation.box_iou(cand.box, lab.box), default=None)
                if match is not None and evaluation.box_iou(cand.box, match.box) >= 0.5:
                    e = float(np.hypot(cand.u - match.center_uv[0], cand.v - match.center_uv[1]))
                    c.err_px.append(e)
                    c.err_px_by_type.setdefault(match.type_name, []).append(e)
                    c.err_mm.append(1000 * e * match.center_depth / frame.K[0, 0])
        if hasattr(proposer, "detect"):  # every box above the floor, before any grasp stage: mAP as the field takes it
            c.boxed = True  # a detector has AP even where nothing it proposes clears its own threshold
            c.detections += [_detection(image_id, d.box, d.score, d.class_id) for d in proposer.detect(obs)]
        if len(c.examples) < EXAMPLES:
            c.examples.append(pictures.proposals_image(frame, candidates))
        top = candidates[0] if candidates else None
        c.top_rects.append(None if top is None else top.rect if top.rect is not None else _candidate_rect(top, frame))
        c.gt_rects.append(rects_of.get(image_id, []))
    return c

def _f(x, digits=3) -> str:
    return "-" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.{digits}f}"


def _threshold_rows(t: dict | None) -> list[tuple[str, str]]:
    if not t:
        return []
    return [("at the proposer's threshold: precision / recall / F1 (IoU 0.5)",
             f"{_f(t['precision'])} / {_f(t['recall'])} / {_f(t['f1'])}"),
            ("mean IoU of true positives", _f(t["mean_iou"])),
            ("true positives' box area / ground truth's", _f(t.get("area_ratio"))),
            ("boxes (false)", f"{t['boxes']} ({t['false_boxes']})"),
            ("frames with every part found once and no false box", _f(t["frames_exact"]))]


def format_metrics(m: dict) -> str:
    def ci(key: str) -> str:
        lo_hi = (m.get("ci95") or {}).get(key)
        return _f(m[key]) + (f" ({lo_hi[0]:.3f}-{lo_hi[1]:.3f})" if lo_hi else "")

    rows = [("frames", str(m["frames"])), ("mAP50 (95% CI, bootstrap over frames)", ci("map50")),
            ("mAP50-95 (95% CI)", ci("map50_95")), ("AP_small (COCO, < 32^2 px; 95% CI)", ci("ap_small")),
            ("AP rho < 0.01", _f(m["ap_rho_small"])),
            ("recall rho < 0.01 (IoU 0.5)", _f(m["recall_small"])),
            ("Cornell accuracy (30 deg, J > 0.25)", _f(m["cornell_accuracy"])),
            *_threshold_rows(m.get("at_threshold")),
            ("center error px (mean / median)",
             f"{_f(m['center_error_px'], 2)} / {_f(m['center_error_px_median'], 2)}"),
            ("center error mm (mean)", _f(m["center_error_mm"], 2)),
            ("latency ms (mean / p95)", f"{_f(m['latency_ms'], 1)} / {_f(m['latency_ms_p95'], 1)}")]
    lines = [f"## {m['proposer']} on {m['data']} ({m['split']})", "", "| metric | value |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in rows]
    if "network" in m:
        n = m["network"]
        lines += [f"| network params / GFLOPs | {n['params'] / 1e6:.2f} M / {n['gflops']:.2f} |",
                  f"| network latency ms, batch 1, median of 100 ({n['threads']} threads) | "
                  f"{n['latency_ms_median']:.1f} |"]
    if m.get("center_error_px_by_type"):
        lines += ["", "| part type | matched proposals | center error px (mean / median) |", "|---|---|---|"]
        lines += [f"| {t} | {e['matched']} | {e['mean']:.2f} / {e['median']:.2f} |"
                  for t, e in m["center_error_px_by_type"].items()]
    lines += ["", "| size bin (px) | count | AP50 | AP50-95 |", "|---|---|---|---|"]
    lines += [f"| {k} | {v['count']} | {_f(v['ap50'])} | {_f(v['ap50_95'])} |" for k, v in m["ap_by_size"].items()]
    return "\n".join(lines) + "\n"
