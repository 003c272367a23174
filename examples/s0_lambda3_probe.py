"""Does S0's grasp-centre correction learn, and at which weight lambda_3 of L_grasp (S0 eq. 12)?

S0 gives no value for lambda_3.  This probe fine-tunes one trained soe-yolov8-n weights file on the training splits
of the study's datasets at each lambda_3 asked for (the same batches for each: one seed), and measures on their
validation splits, per part type, how far the learned grasp centre of the detection matched to each label
(IoU >= 0.5, the proposer's threshold) lies from the labelled grasp centre, and how far the box centre does.
A terminal's grasp point is on its sleeve, 14-15 px from its box centre at 640x480: a correction that has learnt
it brings the first figure well below the second.

    python examples/s0_lambda3_probe.py --weights runs/s0-seeds/train/soe-yolov8-n/seed0/best.pt \
        --lambda3 1 3 10 --iters 160 --out docs/results/s0-lambda3/iters160

Writes OUT/probe.json and OUT/probe.md; validation frames only (the test splits stay unseen)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import torch

from binpick.detector import dataset
from binpick.detector.evaluation import box_iou
from binpick.detector.weights_file import load_weights
from binpick.detector.yolo.data import DetectionSamples
from binpick.detector.yolo.infer import detect
from binpick.detector.yolo.loss import DetectionLoss
from binpick.detector.yolo.train import validate

DATA = ("data/bin1000", "data/conveyor600", "data/dense600", "data/fixture400")


def _maps(model, roots: list[Path], frames: int) -> dict:
    """mAP50 and mAP50-95 on the first `frames` validation frames of each dataset."""
    return {k: v for k, v in validate(model, roots, "val", frames).items() if k in ("map50", "map50_95")}


def centre_errors(model, roots: list[Path], frames: int) -> dict:
    """Per part type over the first `frames` validation frames of each dataset: mean px from the labelled grasp
    centre of the matched detection's learned centre ("learned") and of its box centre ("box"), and matches."""
    found: dict[str, list] = {}
    for root in roots:
        for fid in dataset.split_ids(root, "val")[:frames]:
            frame = dataset.load_frame(root, fid)
            d = detect(model, frame.rgb)
            for lab in frame.labels:
                if not len(d.scores):
                    break
                iou = [box_iou(lab.box, box) for box in d.boxes.astype(float)]
                k = int(np.argmax(iou))
                if iou[k] < 0.5:
                    continue
                box_centre = (d.boxes[k, :2] + d.boxes[k, 2:]) / 2
                found.setdefault(lab.type_name, []).append((np.linalg.norm(d.centers[k] - lab.center_uv),
                                                            np.linalg.norm(box_centre - lab.center_uv)))
    return {t: {"learned": float(np.mean([e[0] for e in v])), "box": float(np.mean([e[1] for e in v])),
                "matched": len(v)} for t, v in sorted(found.items())}


def probe(weights: str, roots: list[Path], lambda3: float, iters: int, lr: float, frames: int, seed: int,
          crop: int = 320) -> dict:
    """Fine-tune `weights` for `iters` batches of 8 crops of `crop` px (SGD at `lr`) with L_grasp weighted lambda3,
    then measure."""
    torch.manual_seed(seed)
    net = load_weights(Path(weights))
    samples = DetectionSamples(roots, "train", net.cfg.class_ids, crop=crop, mosaic=0.5, seed=seed)
    loss_fn = DetectionLoss(dataclasses.replace(net.cfg, soe=dataclasses.replace(net.cfg.soe, lambda_grasp=lambda3)))
    opt = torch.optim.SGD(net.parameters(), lr=lr, momentum=0.937, nesterov=True)
    grasp = []
    net.train()
    for _ in range(iters):
        images, targets = samples.batch(8, 1)
        loss, parts = loss_fn(net(images, targets.small_prior()), targets)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
        opt.step()
        grasp.append(parts["grasp"])
    net.eval()
    return {"lambda3": lambda3, "iters": iters, "lr": lr, "L_grasp_last_40": float(np.mean(grasp[-40:])),
            "centre_error_px": centre_errors(net, roots, frames), **_maps(net, roots, frames)}


def table(rows: list[dict], before: dict) -> str:
    """One row per part type: px from the labelled grasp centre of the box centre and of the learned centre, at
    the start and after fine-tuning at each lambda_3; then L_grasp and the validation mAPs."""
    head = ["", "box centre, start", "learned, start", *[f"learned, lambda_3 = {r['lambda3']:g}" for r in rows]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for t, e in before["centre_error_px"].items():
        cells = [f"{r['centre_error_px'][t]['learned']:.2f}" if t in r["centre_error_px"] else "-" for r in rows]
        lines.append(f"| {t} ({e['matched']}) | {e['box']:.2f} | {e['learned']:.2f} | " + " | ".join(cells) + " |")
    lines.append("| L_grasp, last 40 batches | | | " + " | ".join(f"{r['L_grasp_last_40']:.3f}" for r in rows) + " |")
    for key, name in (("map50", "val mAP50"), ("map50_95", "val mAP50-95")):
        lines.append(f"| {name} | | {before[key]:.3f} | " + " | ".join(f"{r[key]:.3f}" for r in rows) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", required=True)
    ap.add_argument("--data", nargs="+", default=list(DATA), help="datasets: train splits tune, val splits measure")
    ap.add_argument("--lambda3", type=float, nargs="+", default=[1.0, 3.0, 10.0])
    ap.add_argument("--iters", type=int, default=160)
    ap.add_argument("--lr", type=float, default=0.002)
    ap.add_argument("--frames", type=int, default=30, help="validation frames per dataset")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--crop", type=int, default=320, help="training crop, px (the study's)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    torch.set_num_threads(1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = load_weights(Path(args.weights))
    roots = [Path(d) for d in args.data]
    before = {"centre_error_px": centre_errors(start, roots, args.frames), **_maps(start, roots, args.frames)}
    rows = []
    for lam in args.lambda3:
        rows.append(probe(args.weights, roots, lam, args.iters, args.lr, args.frames, args.seed, args.crop))
        print(f"lambda_3 = {lam:g}: {json.dumps(rows[-1]['centre_error_px'])}", flush=True)
    record = {"weights": args.weights, "data": args.data, "before": before, "rows": rows}
    (out / "probe.json").write_text(json.dumps(record, indent=1))
    (out / "probe.md").write_text(f"# S0's lambda_3 probe\n\n`{args.weights}` fine-tuned {args.iters} batches of 8 "
                                  f"at lr {args.lr:g} (seed {args.seed}) on {', '.join(args.data)}; validation, "
                                  f"first {args.frames} frames of each\n\n{table(rows, before)}\n")
    print(table(rows, before))


if __name__ == "__main__":
    main()
