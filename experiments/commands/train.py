"""`binpick train`: a detector on binpick datasets (detector.yolo.train.train, detector.msgd.train.train_msgd)."""

from __future__ import annotations

from pathlib import Path

from binpick.detector.training_limits import TRAINING_LIMITS
from binpick.experiments.cli_options import Number, add_device, add_resume, add_seed, bool_or_number, out_path, pairs
from binpick.sim.errors import ConfigError

NAME = "train"
HELP = "train a detector on binpick datasets (CPU or --device cuda, checkpoints, --resume)"


def _limit(name: str) -> Number:
    return Number(*TRAINING_LIMITS[name])


def input_size(text: str | None) -> tuple[int, int] | None:
    """--input-size WxH: (W, H) px (the model config checks the sizes)."""
    if text is None:
        return None
    w, x, h = text.lower().partition("x")
    if not (x and w.isdigit() and h.isdigit()):
        raise ConfigError(f"--input-size must be WxH in px, e.g. 416x416, got {text!r}")
    return int(w), int(h)


def add_arguments(p) -> None:
    p.add_argument("--model", default="yolov8-n",
                   help="yolov8-n|s, yolov8-p2-n|s, soe-yolov8-n|s, csam-yolov8-n|s, yolox-n|s, yolox-shrink-n|s, msgd")
    p.add_argument("--data", type=Path, nargs="+", required=True,
                   help="dataset folders made by `binpick datagen` (train splits pooled)")
    p.add_argument("--soe-set", dest="soe_sets", action="append", default=[], metavar="NAME=true|false|NUMBER",
                   help="S0 module switch or parameter for the ablation, e.g. fusion=false (soe-yolov8 only)")
    p.add_argument("--msgd-set", dest="msgd_sets", action="append", default=[], metavar="NAME=true|false|NUMBER",
                   help="msgd option, e.g. background=false, top_down=false, rgbd=false (msgd only)")
    p.add_argument("--folds", type=_limit("folds"), default=0,
                   help="msgd: k-fold cross-validation over all frames (S4: 5)")
    p.add_argument("--fold", type=Number(0, TRAINING_LIMITS["folds"][1] - 1), default=0,
                   help="msgd: the held-out fold, 0 .. folds - 1")
    p.add_argument("--split-by", default="image", help="msgd folds: image or object (by part type)")
    p.add_argument("--pairs", type=_limit("pairs"), default=1,
                   help="consecutive-frame pairs per batch where data has them")
    p.add_argument("--val-frames", type=_limit("val_frames"), default=40,
                   help="validation frames per dataset each epoch")
    out_path(p, "run folder: last.pt, best.pt, log.csv, training.png", required=True)
    p.add_argument("--epochs", type=_limit("epochs"), default=30)
    p.add_argument("--batch", type=_limit("batch"), default=8)
    p.add_argument("--imgsz", type=_limit("crop"), default=320,
                   help="training crop size, px (inference runs at full size, or at --input-size)")
    p.add_argument("--input-size", default=None, metavar="WxH",
                   help="YOLO family: frames resized to W x H px before the network, in training and at inference "
                        "(S3's Darknet: 416x416; default: the frames as they are)")
    p.add_argument("--init", default=None, metavar="WEIGHTS",
                   help="YOLO family: start from this weights file (fine-tuning; its classes must cover the data's)")
    p.add_argument("--iters", type=_limit("iters"), default=None, help="batches per epoch (default: one pass)")
    add_seed(p, "training seed")
    add_device(p)
    add_resume(p, "training run")


def run(args) -> int:
    from binpick.detector import dataset

    data = tuple(str(d) for d in args.data)
    if args.model == "msgd":
        from binpick.detector.msgd.train import MSGDTrainConfig, train_msgd

        if args.soe_sets or args.init or args.input_size:
            raise ConfigError("--soe-set belongs to --model soe-yolov8-n|s, --init and --input-size to the YOLO family")
        options = {k: bool_or_number(k, v, "--msgd-set") for k, v in pairs(args.msgd_sets, "--msgd-set").items()}
        cfg = MSGDTrainConfig(data=data, out=str(args.out), msgd=options, epochs=args.epochs, iters=args.iters or 60,
                              batch=args.batch, crop=args.imgsz, folds=args.folds, fold=args.fold,
                              split_by=args.split_by, val_frames=args.val_frames, seed=args.seed)
        trainer = train_msgd
    else:
        from binpick.detector.yolo.train import TrainConfig, train

        if args.msgd_sets or args.folds:
            raise ConfigError("--msgd-set and --folds belong to --model msgd")
        soe = {k: bool_or_number(k, v, "--soe-set") for k, v in pairs(args.soe_sets, "--soe-set").items()}
        cfg = TrainConfig(model=args.model, data=data, out=str(args.out), epochs=args.epochs, batch=args.batch,
                          crop=args.imgsz, iters=args.iters, seed=args.seed, soe=soe, pairs=args.pairs,
                          val_frames=args.val_frames, init=args.init, input_size=input_size(args.input_size))
        trainer = train
    for root in args.data:
        dataset.read_splits(root)
    report = trainer(cfg, resume=args.resume, progress=not args.no_progress, device=args.device)
    last = report["history"][-1] if report["history"] else {}
    if args.model == "msgd":
        print(f"{report['epochs_run']} epochs; last held-out Cornell accuracy "
              f"{last.get('cornell_accuracy', float('nan')):.3f}; weights {report['weights']}")
    else:
        print(f"{report['epochs_run']} epochs; last val mAP50 {last.get('map50', float('nan')):.3f}, "
              f"AP_small {last.get('ap_small', float('nan')):.3f}; best weights {report['weights']}")
    return 0
