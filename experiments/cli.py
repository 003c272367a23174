"""Command line: `binpick trials | datagen | eval | stats | measure | train | report | render | gallery |
calibrate | bench`.

Bad input ends with one line on stderr naming the problem and the valid choices, and
exit code 2; results already written are never touched by a refused run.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from sim.errors import BinpickError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


class _Number:
    """argparse type of every numeric option: an int (or a float) within [low, high], checked while parsing,
    before any work; the error names the option (argparse adds it) and the valid range."""

    def __init__(self, low, high, kind=int) -> None:
        self.low, self.high, self.kind = low, high, kind
        self.valid = f"an integer {low}-{high:,}" if kind is int else f"a number in [{low}, {high}]"

    def __call__(self, text: str):
        try:
            value = self.kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expects {self.valid}, got {text!r}") from None
        if not self.low <= value <= self.high:  # NaN fails too
            raise argparse.ArgumentTypeError(f"must be {self.valid}, got {text}")
        return value


def _pairs(items: list[str], what: str) -> dict[str, str]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"{what} expects name=value, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def _scene_config(args):
    """The SceneConfig of --scene with the --set overrides applied."""
    from sim.config import apply_overrides, scene_config

    return apply_overrides(scene_config(args.scene), _pairs(args.sets, "--set"))


def _proposer_args(args) -> dict:
    """--proposer-set name=value pairs, numbers converted."""
    out = {}
    for k, v in _pairs(args.proposer_sets, "--proposer-set").items():
        try:
            out[k] = int(v) if v.lstrip("-").isdigit() else float(v)
        except ValueError:
            out[k] = v
    return out


def _bool_or_number(name: str, value: str, flag: str = "--soe-set") -> bool | int | float:
    if value.lower() in ("true", "false"):
        return value.lower() == "true"
    try:
        return int(value) if value.lstrip("-").isdigit() else float(value)
    except ValueError:
        raise ValueError(f"{flag} {name} expects true, false or a number, got {value!r}") from None


def _build_parser() -> argparse.ArgumentParser:
    from detector.proposer import PROPOSERS
    from detector.training_limits import TRAINING_LIMITS
    from experiments.limits import (
        MAX_BENCH_RUNS,
        MAX_FRAMES,
        MAX_MEASURE,
        MAX_SEED,
        MAX_SEQUENCE_LENGTH,
        MAX_SOAK_TRIALS,
        MAX_TRIALS,
        MAX_WORKERS,
    )
    from sim.calibration_board import MAX_VIEWS, MIN_VIEWS
    from sim.config import SCENES

    seed = _Number(0, MAX_SEED)
    workers = _Number(1, min(MAX_WORKERS, 4 * (os.cpu_count() or 1)))

    def _train(name: str) -> _Number:
        return _Number(*TRAINING_LIMITS[name])

    p = _Parser(prog="binpick", description="Closed-loop simulated bin-picking benchmark.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    t = sub.add_parser("trials", help="run seeded first-attempt grasp trials and print the success table")
    t.add_argument("--scene", default="bin-v0", help=f"scene id ({', '.join(SCENES)})")
    t.add_argument("--proposer", default="oracle", help=f"grasp proposer ({', '.join(PROPOSERS)})")
    t.add_argument("--trials", type=_Number(1, MAX_TRIALS), default=10, help="number of trials (default 10)")
    t.add_argument("--seed", type=seed, default=0, help="run seed; trial seeds derive from it")
    t.add_argument("--workers", type=workers, default=1, help="parallel worker processes")
    t.add_argument("--out", type=Path, default=None,
                   help="results folder (default runs/SCENE_PROPOSER_seedS_TIME)")
    t.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE",
                   help="scene option, e.g. parts=8 or light=0.6 (repeatable)")
    t.add_argument("--proposer-set", dest="proposer_sets", action="append", default=[], metavar="NAME=VALUE",
                   help="proposer option, e.g. noise_px=2 for the oracle (repeatable)")
    t.add_argument("--resume", action="store_true", help="continue the run already in --out")
    t.add_argument("--video", type=_Number(0, MAX_TRIALS), default=0, metavar="K",
                   help="record the first K trials as MP4 (view camera)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    g = sub.add_parser("datagen", help="generate a labeled synthetic dataset (COCO, YOLO, Cornell labels)")
    g.add_argument("--scene", default="bin-v0", help=f"scene id ({', '.join(SCENES)})")
    g.add_argument("--frames", type=_Number(1, MAX_FRAMES), default=100, help="number of frames")
    g.add_argument("--seed", type=seed, default=0, help="dataset seed")
    g.add_argument("--out", type=Path, required=True, help="dataset folder (new, or one to --resume)")
    g.add_argument("--workers", type=workers, default=1, help="parallel worker processes")
    g.add_argument("--splits", default="7:1:2", help="train:val:test weights per sequence (default 7:1:2)")
    g.add_argument("--split-mode", default="sequence", help="sequence (default) or object (disjoint part types)")
    g.add_argument("--sequence-length", type=_Number(1, MAX_SEQUENCE_LENGTH), default=1,
                   help="consecutive frames per scene, 30 Hz")
    g.add_argument("--float-depth", action="store_true", help="also store float32 depth (.npy)")
    g.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE", help="scene option")
    g.add_argument("--resume", action="store_true", help="finish the dataset already in --out")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    e = sub.add_parser("eval", help="run a proposer over a dataset split: COCO AP, small-object AP, Cornell, latency")
    e.add_argument("--proposer", default="oracle", help=f"grasp proposer ({', '.join(PROPOSERS)})")
    e.add_argument("--data", type=Path, required=True, help="dataset folder made by `binpick datagen`")
    e.add_argument("--split", default="test", help="train, val or test (default test)")
    e.add_argument("--out", type=Path, required=True, help="folder for metrics.json, metrics.md and plots")
    e.add_argument("--proposer-set", dest="proposer_sets", action="append", default=[], metavar="NAME=VALUE",
                   help="proposer option (repeatable)")
    st = sub.add_parser("stats", help="dataset statistics (S0 Fig. 3): area histogram, centre density, occlusion")
    st.add_argument("data", type=Path, help="dataset folder made by `binpick datagen`")
    st.add_argument("--out", type=Path, default=None, help="folder for the PNG and JSON (default DATA/stats)")
    ms = sub.add_parser("measure", help="measure the classical estimators against ground truth (JSON)")
    ms.add_argument("what", help="angles, depth-repair, segmentation or anchors (S4 Table 1, needs --data)")
    ms.add_argument("--data", type=Path, default=None, help="anchors: the dataset whose rectangles are matched")
    ms.add_argument("--out", type=Path, default=None, help="JSON file to write (default: print only)")
    ms.add_argument("--seed", type=seed, default=0, help="seed")
    ms.add_argument("--repeats", type=_Number(1, MAX_MEASURE), default=30, help="angles: repeats per angle")
    ms.add_argument("--frames", type=_Number(1, MAX_MEASURE), default=10, help="depth-repair, segmentation: frames")
    tr = sub.add_parser("train", help="train a detector on binpick datasets (CPU, checkpoints, --resume)")
    tr.add_argument("--model", default="yolov8-n",
                    help="yolov8-n|s, yolov8-p2-n|s, soe-yolov8-n|s, csam-yolov8-n|s, yolox-n|s, yolox-shrink-n|s, "
                         "msgd")
    tr.add_argument("--data", type=Path, nargs="+", required=True,
                    help="dataset folders made by `binpick datagen` (train splits pooled)")
    tr.add_argument("--soe-set", dest="soe_sets", action="append", default=[], metavar="NAME=true|false|NUMBER",
                    help="S0 module switch or parameter for the ablation, e.g. fusion=false (soe-yolov8 only)")
    tr.add_argument("--msgd-set", dest="msgd_sets", action="append", default=[], metavar="NAME=true|false|NUMBER",
                    help="msgd option, e.g. background=false, top_down=false, rgbd=false (msgd only)")
    tr.add_argument("--folds", type=_train("folds"), default=0,
                    help="msgd: k-fold cross-validation over all frames (S4: 5)")
    tr.add_argument("--fold", type=_Number(0, TRAINING_LIMITS["folds"][1] - 1), default=0,
                    help="msgd: the held-out fold, 0 .. folds - 1")
    tr.add_argument("--split-by", default="image", help="msgd folds: image or object (by part type)")
    tr.add_argument("--pairs", type=_train("pairs"), default=1,
                    help="consecutive-frame pairs per batch where data has them")
    tr.add_argument("--val-frames", type=_train("val_frames"), default=40,
                    help="validation frames per dataset each epoch")
    tr.add_argument("--out", type=Path, required=True, help="run folder: last.pt, best.pt, log.csv, training.png")
    tr.add_argument("--epochs", type=_train("epochs"), default=30)
    tr.add_argument("--batch", type=_train("batch"), default=8)
    tr.add_argument("--imgsz", type=_train("crop"), default=320,
                    help="training crop size, px (inference runs at full size)")
    tr.add_argument("--iters", type=_train("iters"), default=None, help="batches per epoch (default: one pass)")
    tr.add_argument("--seed", type=seed, default=0)
    tr.add_argument("--resume", action="store_true", help="continue the run in --out")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    rp = sub.add_parser("report", help="S0-style tables (Markdown + CSV) and a Pareto plot from run folders")
    rp.add_argument("dirs", type=Path, nargs="+", help="folders of `binpick trials` and `binpick eval` runs")
    rp.add_argument("--out", type=Path, default=None, help="report folder (report.md, CSVs, plots)")
    rp.add_argument("--table", default=None,
                    help="print one README table: scenes, runs, proposers, pairs, light, bits, detection, threshold")
    rp.add_argument("--by", default=None, choices=["light"], help="print success by a drawn value (= --table light)")
    rp.add_argument("--before", type=Path, default=None, help="--table scenes: closed_loop.csv of an earlier report")
    rp.add_argument("--ship", type=Path, default=None, metavar="DEST",
                    help="copy the runs' records (config, summary or metrics, rows gzip-compressed) into DEST/NAME")
    r = sub.add_parser("render", help="write PNGs of one seeded scene: labelled RGB, depth, segmentation, view")
    r.add_argument("--scene", default="bin-v0", help=f"scene id ({', '.join(SCENES)})")
    r.add_argument("--seed", type=seed, default=0, help="scene seed")
    r.add_argument("--out", type=Path, default=Path("docs"), help="folder for the PNGs")
    r.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE", help="scene option")
    c = sub.add_parser("calibrate", help="calibrate a scene's camera (checkerboard + hand-eye) and print the residual")
    c.add_argument("--scene", default="bin-v0", help=f"scene id ({', '.join(SCENES)})")
    c.add_argument("--seed", type=seed, default=0, help="scene seed")
    c.add_argument("--views", type=_Number(MIN_VIEWS, MAX_VIEWS), default=20, help="board views")
    c.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE", help="scene option")
    gl = sub.add_parser("gallery", help="write one PNG: RGB, depth and a view of every scene")
    gl.add_argument("--out", type=Path, default=Path("docs/gallery.png"), help="PNG to write")
    gl.add_argument("--seed", type=seed, default=1, help="scene seed")
    gl.add_argument("--scenes", default=",".join(SCENES), help="comma-separated scene ids (default: all)")
    b = sub.add_parser("bench", help="measure physics, rendering, IK and trial speed; write JSON + Markdown")
    b.add_argument("--out", type=Path, default=Path("bench"), help="report folder")
    b.add_argument("--trials", type=_Number(1, MAX_BENCH_RUNS), default=10, help="bin-v0 trials per worker setting")
    b.add_argument("--scene-trials", type=_Number(1, MAX_BENCH_RUNS), default=3,
                   help="oracle trials per scene for seconds per trial")
    b.add_argument("--detectors", action="store_true",
                   help="instead: size and batch-1 CPU latency of every detector variant, torch and ONNX Runtime")
    b.add_argument("--runs", type=_Number(1, MAX_BENCH_RUNS), default=100,
                   help="--detectors: timed runs per model (median reported)")
    b.add_argument("--soak", type=_Number(1, MAX_SOAK_TRIALS), metavar="N",
                   help="instead: N oracle trials across every scene with faults injected (docs/DESIGN.md, Soak)")
    b.add_argument("--fault-rate", type=_Number(0.0, 0.5, float), default=0.01,
                   help="--soak: probability a trial's settling blows up")
    b.add_argument("--kill-rate", type=_Number(0.0, 0.5, float), default=0.002,
                   help="--soak: probability a worker is killed after a row")
    b.add_argument("--workers", type=_Number(2, MAX_WORKERS), default=2, help="--soak: worker processes (2 or more)")
    b.add_argument("--seed", type=seed, default=0, help="--soak: run seed")
    b.add_argument("--resume", action="store_true", help="--soak: continue the soak in --out")
    return p


def _cmd_trials(args) -> int:
    from experiments.trials import TrialSpec, run_trials

    config = _scene_config(args)
    if args.out is None:
        import time

        args.out = Path("runs") / f"{args.scene}_{args.proposer}_seed{args.seed}_{time.strftime('%Y%m%d-%H%M%S')}"
    spec = TrialSpec(scene=args.scene, scene_config=config, proposer=args.proposer,
                     proposer_args=_proposer_args(args), seed=args.seed)
    summary = run_trials(spec, args.trials, args.out, workers=args.workers, resume=args.resume, video=args.video,
                         progress=not args.no_progress)
    print(summary["table"])
    print(f"results in {args.out}/ (attempts.jsonl, summary.json, summary.md)")
    return 0


def _cmd_datagen(args) -> int:
    from experiments.datagen import DatagenSpec, generate

    try:
        ratios = tuple(int(x) for x in args.splits.split(":"))
    except ValueError:
        raise ValueError(f"--splits expects three integers like 7:1:2, got {args.splits!r}") from None
    config = _scene_config(args)
    spec = DatagenSpec(scene=args.scene, scene_config=config, frames=args.frames, seed=args.seed,
                       sequence_length=args.sequence_length, split_ratios=ratios, split_mode=args.split_mode,
                       float_depth=args.float_depth)
    report = generate(spec, args.out, workers=args.workers, resume=args.resume, progress=not args.no_progress)
    rate = report["frames_per_s"]
    print(f"{report['written']} frames written in {report['seconds']:.1f} s"
          + (f" ({rate:.1f} frames/s, {args.workers} workers)" if rate else ""))
    for split, c in report["splits"].items():
        print(f"  {split}: {c['frames']} frames, {c['annotations']} labeled parts")
    print(f"dataset in {args.out}/ (coco/, yolo/data.yaml, cornell/)")
    return 0


def _cmd_eval(args) -> int:
    from experiments.eval_run import evaluate

    metrics = evaluate(args.proposer, args.data, args.split, args.out,
                       _proposer_args(args))
    print(metrics["table"])
    print(f"metrics in {args.out}/ (metrics.json, metrics.md, pr_curve.png, ap_by_size.png, examples.png)")
    return 0


def _cmd_stats(args) -> int:
    import json

    from experiments.stats import write_stats

    out = args.out or args.data / "stats"
    summary = write_stats(args.data, out)
    print(json.dumps(summary, indent=2))
    print(f"wrote {out}/dataset_stats.png and dataset_stats.json")
    return 0


def _cmd_measure(args) -> int:
    import json

    from experiments.measure import MEASURES

    if args.what not in MEASURES:
        raise ValueError(f"unknown measurement {args.what!r}; valid: {', '.join(MEASURES)}")
    kwargs = {"repeats": args.repeats} if args.what == "angles" else {"frames": args.frames}
    if args.what == "anchors":
        kwargs["data"] = args.data
    result = MEASURES[args.what](seed=args.seed, **kwargs)
    text = json.dumps(result, indent=2)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    print(text)
    return 0


def _cmd_train(args) -> int:
    from detector import dataset
    from detector.yolo.train import TrainConfig, train

    if args.model == "msgd":
        return _train_msgd(args)
    if args.msgd_sets or args.folds:
        raise ValueError("--msgd-set and --folds belong to --model msgd")
    soe = {k: _bool_or_number(k, v) for k, v in _pairs(args.soe_sets, "--soe-set").items()}
    cfg = TrainConfig(model=args.model, data=tuple(str(d) for d in args.data), out=str(args.out),
                      epochs=args.epochs, batch=args.batch, crop=args.imgsz, iters=args.iters, seed=args.seed,
                      soe=soe, pairs=args.pairs, val_frames=args.val_frames)
    for root in args.data:
        dataset.read_splits(root)
    report = train(cfg, resume=args.resume, progress=not args.no_progress)
    last = report["history"][-1] if report["history"] else {}
    print(f"{report['epochs_run']} epochs; last val mAP50 {last.get('map50', float('nan')):.3f}, "
          f"AP_small {last.get('ap_small', float('nan')):.3f}; best weights {report['weights']}")
    return 0


def _train_msgd(args) -> int:
    from detector import dataset
    from detector.msgd.train import MSGDTrainConfig, train_msgd

    if args.soe_sets:
        raise ValueError("--soe-set belongs to --model soe-yolov8-n|s")
    options = {k: _bool_or_number(k, v, "--msgd-set") for k, v in _pairs(args.msgd_sets, "--msgd-set").items()}
    cfg = MSGDTrainConfig(data=tuple(str(d) for d in args.data), out=str(args.out), msgd=options, epochs=args.epochs,
                          iters=args.iters or 60, batch=args.batch, crop=args.imgsz, folds=args.folds, fold=args.fold,
                          split_by=args.split_by, val_frames=args.val_frames, seed=args.seed)
    for root in args.data:
        dataset.read_splits(root)
    report = train_msgd(cfg, resume=args.resume, progress=not args.no_progress)
    last = report["history"][-1] if report["history"] else {}
    accuracy = last.get("cornell_accuracy", float("nan"))
    print(f"{report['epochs_run']} epochs; last held-out Cornell accuracy {accuracy:.3f}; weights {report['weights']}")
    return 0


def _cmd_report(args) -> int:
    from experiments.report import write_report

    missing = [str(d) for d in args.dirs if not d.is_dir()]
    if missing:
        raise ValueError(f"not a run folder: {', '.join(missing)}")
    if args.ship is not None:
        from experiments.results import ship_run

        for d in args.dirs:
            print(ship_run(d, args.ship))
        return 0
    if args.table or args.by:
        from experiments.readme_tables import readme_table

        print(readme_table(args.dirs, args.table or args.by, args.before), end="")
        return 0
    if args.out is None:
        raise ValueError("report needs --out FOLDER (or --table NAME, --by light, --ship DEST)")

    print(write_report(args.dirs, args.out))
    print(f"report in {args.out}/ (report.md, *.csv, pareto.png)")
    return 0


def _cmd_calibrate(args) -> int:
    from controllers.calibration import calibrate
    from controllers.start_pose import make_scene

    scene = make_scene(_scene_config(args))
    result = calibrate(scene, args.seed, views=args.views)
    scene.close()
    print(f"{args.scene} {scene.camera} camera, seed {args.seed}: {result.views} views, reprojection "
          f"{result.reprojection_px:.3f} px, pose error {result.position_error_mm:.2f} mm / "
          f"{result.rotation_error_deg:.3f} deg, fx {result.K[0, 0]:.1f} px")
    return 0


def _cmd_gallery(args) -> int:
    from experiments.pictures import scene_gallery, write_png
    from sim.config import scene_config

    ids = [s for s in args.scenes.split(",") if s]
    if not ids:
        raise ValueError("--scenes names no scene; give comma-separated scene ids or leave it out for all")
    if args.out.suffix.lower() != ".png":
        raise ValueError(f"--out must be a .png file, got {args.out}")
    for scene_id in ids:
        scene_config(scene_id)  # unknown ids: one clear line
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_png(args.out, scene_gallery(ids, args.seed))
    print(f"wrote {args.out}")
    return 0


def _cmd_render(args) -> int:
    from controllers.start_pose import make_scene
    from experiments.pictures import contact_sheet, depth_image, observe_labelled, segmentation_image, write_png
    from sim.scene import VIEW_CAMERA

    config = _scene_config(args)
    args.out.mkdir(parents=True, exist_ok=True)
    scene = make_scene(config)
    try:
        scene.reset(args.seed)
        frame, labelled = observe_labelled(scene)
        images = [labelled, depth_image(frame.depth), segmentation_image(frame.seg), scene.renderer.rgb(VIEW_CAMERA)]
    finally:
        scene.close()
    titles = [f"{args.scene} seed {args.seed}: RGB, boxes, oracle grasp", "depth (near = bright)",
              "instance segmentation", "view camera"]
    names = ["rgb", "depth", "seg", "view"]
    for name, img in zip(names, images, strict=True):
        write_png(args.out / f"{args.scene}_{name}.png", img)
    write_png(args.out / f"{args.scene}_sheet.png", contact_sheet(images, titles))
    print(f"wrote {args.out}/{args.scene}_{{rgb,depth,seg,view,sheet}}.png")
    return 0


def _cmd_bench(args) -> int:
    from experiments.bench import run_bench

    if args.detectors:
        from experiments.detector_bench import bench_detectors

        print(bench_detectors(args.out, runs=args.runs)["markdown"])
        return 0
    if args.soak is not None:
        from experiments.soak import run_soak

        print(run_soak(args.out, args.soak, seed=args.seed, fault_rate=args.fault_rate, kill_rate=args.kill_rate,
                       workers=args.workers, resume=args.resume)["markdown"])
        return 0
    report = run_bench(args.out, trials=args.trials, scene_trials=args.scene_trials)
    print(report["markdown"])
    return 0


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    if hasattr(signal, "SIGPIPE"):  # `binpick ... | head` ends quietly
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # a usage error (its one line is printed) or --help: the exit code, returned
        return e.code if isinstance(e.code, int) else 2
    try:
        commands = {"trials": _cmd_trials, "datagen": _cmd_datagen, "eval": _cmd_eval, "stats": _cmd_stats,
                    "measure": _cmd_measure, "train": _cmd_train, "report": _cmd_report,
                    "render": _cmd_render, "gallery": _cmd_gallery, "calibrate": _cmd_calibrate, "bench": _cmd_bench}
        return commands[args.command](args)
    except TypeError as e:  # unknown keyword of a proposer
        print(f"binpick: error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"binpick: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a path that cannot be read or written: the path and the reason, without "[Errno N]"
        where = f"{e.filename}: " if e.filename else ""
        print(f"binpick: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except BinpickError as e:  # not bad input: the simulation itself failed (a blow-up), or a proposer peeked
        print(f"binpick: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("binpick: interrupted; finished trials are saved, rerun with --resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
