"""`binpick train`: SGD (momentum 0.937, lr 0.01 cosine, weight decay 5e-4) on crops and mosaics,
a checkpoint every epoch (`--resume` continues), validation mAP each epoch, early stopping,
CSV log and PNG plots.  Seeded: the same config trains the same weights."""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import torch

from binpick.detector import dataset
from binpick.detector.evaluation import coco_metrics
from binpick.detector.training_limits import check_training_options
from binpick.detector.training_run import fit, training_device
from binpick.detector.weights_file import save_weights
from binpick.detector.yolo.config import ModelConfig, SOEConfig
from binpick.detector.yolo.data import DetectionSamples, dataset_class_ids
from binpick.detector.yolo.infer import detect
from binpick.detector.yolo.loss import DetectionLoss
from binpick.detector.yolo.model import Detector
from binpick.detector.yolo.yolox import YOLOXLoss
from binpick.sim.errors import ConfigError
from binpick.sim.files import read_json, run_lock, write_json_atomic


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """model: e.g. "yolov8-n".  data: dataset folders (their train splits are pooled, their
    val splits validate).  soe: SOEConfig fields to change (the ablation), soe-yolov8 only.
    crop: training crop size, px.  iters: batches per epoch (None: one pass over the train
    frames).  pairs: consecutive-frame pairs per batch where the data has sequences (the
    images of L_cons; every model sees them).  patience: epochs without a better fitness.  init: a weights
    file to start from (fine-tuning): the network and its classes are that file's (the data's classes
    must be among them; `model` and `soe` must match it).  input_size: (W, H) px the frames are resized to
    before the network, in training and at inference (ModelConfig.input_size; None: the frames as they are)."""

    model: str
    data: tuple[str, ...]
    out: str
    soe: dict = dataclasses.field(default_factory=dict)
    epochs: int = 30
    batch: int = 8
    crop: int = 320
    iters: int | None = None
    lr0: float = 0.01
    lrf: float = 0.01
    momentum: float = 0.937
    weight_decay: float = 5e-4
    warmup_epochs: float = 1.0
    mosaic: float = 0.5
    pairs: int = 1
    patience: int = 10
    val_frames: int = 40
    seed: int = 0
    init: str | None = None
    input_size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if isinstance(self.input_size, list):  # as a config file records it
            object.__setattr__(self, "input_size", tuple(self.input_size))
        object.__setattr__(self, "data", tuple(str(d) for d in ([self.data] if isinstance(self.data, str)
                                                                else self.data)))
        self.model_config(num_classes=1)
        check_training_options(self)
        if 2 * self.pairs > self.batch:
            raise ConfigError(f"--pairs must be 0 .. --batch / 2, got {self.pairs}")

    def model_config(self, **kw) -> ModelConfig:
        """The model this run trains; a bad soe option names the valid ones."""
        kw = {"input_size": self.input_size, **kw}
        if not self.soe:
            return ModelConfig.from_name(self.model, **kw)
        valid = {f.name for f in dataclasses.fields(SOEConfig)}
        unknown = set(self.soe) - valid
        if unknown:
            raise ConfigError(f"unknown soe option {sorted(unknown)[0]!r}; valid: {', '.join(sorted(valid))}")
        return ModelConfig.from_name(self.model, soe=SOEConfig(**self.soe), **kw)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        for key in ("init", "input_size"):  # configs recorded before the options existed keep resuming
            if d[key] is None:
                del d[key]
        if "input_size" in d:
            d["input_size"] = list(d["input_size"])
        return d


def _param_groups(model: torch.nn.Module, weight_decay: float):
    decay, no_decay = [], []
    for name, p in model.named_parameters():
        (no_decay if p.ndim <= 1 or name.endswith(".bias") else decay).append(p)
    return [{"params": decay, "weight_decay": weight_decay}, {"params": no_decay, "weight_decay": 0.0}]


def validate(model: Detector, roots: list[Path], split: str, limit: int) -> dict:
    """COCO metrics of the model on the first `limit` frames of the split, pooled over the datasets."""
    images, annotations, dets = [], [], []
    for root in roots:
        ids = set(dataset.split_ids(root, split)[:limit])
        gt = read_json(root / "coco" / f"{split}.json", "a COCO file", hint="; rerun datagen with --resume")
        chosen = [im for im in gt["images"] if im["frame"] in ids]
        renumber = {im["id"]: len(images) + k + 1 for k, im in enumerate(chosen)}  # unique over the datasets
        for im in chosen:
            images.append({**im, "id": renumber[im["id"]]})
            d = detect(model, dataset.load_frame(root, im["frame"]).rgb, conf=0.001)
            for box, score, cls in zip(d.boxes, d.scores, d.classes, strict=True):
                dets.append({"image_id": renumber[im["id"]], "category_id": int(cls) + 1, "score": float(score),
                             "bbox": [float(box[0]), float(box[1]), float(box[2] - box[0]), float(box[3] - box[1])]})
        annotations += [{**a, "id": len(annotations) + k + 1, "image_id": renumber[a["image_id"]]}
                        for k, a in enumerate(a for a in gt["annotations"] if a["image_id"] in renumber)]
    gt = {**gt, "images": images, "annotations": annotations}
    m = coco_metrics(gt, dets)
    return {k: m[k] for k in ("map50", "map50_95", "ap_small", "ap_rho_small", "recall_small")}


def _initial_model(cfg: TrainConfig, data_class_ids: tuple[int, ...]) -> Detector:
    """The network of cfg.init, in training mode, checked against the run: the same model and S0 options, and
    every class of the data among its classes."""
    from binpick.detector.weights_file import load_weights
    from binpick.sim.classes import CLASS_NAMES

    model = load_weights(Path(cfg.init))
    want = cfg.model_config(num_classes=model.cfg.num_classes, class_ids=model.cfg.class_ids)
    if want.to_dict() != model.cfg.to_dict():
        raise ConfigError(f"--init {cfg.init} holds another network than --model {cfg.model} with these options; "
                          "fine-tune it with its own --model and --soe-set")
    missing = sorted(set(data_class_ids) - set(model.cfg.class_ids))
    if missing:
        raise ConfigError(f"--init {cfg.init} detects no {', '.join(CLASS_NAMES[c] for c in missing)}, which the data "
                          "labels; fine-tune on data of its classes or train from the start")
    model.weights_extra = {}
    return model.float().train()


def train(cfg: TrainConfig, resume: bool = False, progress: bool = True, device: str = "cpu") -> dict:
    """Train (or with `resume`, continue) the run cfg.out on `device` (training_run.training_device: cpu, cuda,
    cuda:N; not part of the config, so a run may continue on another device).  Returns epochs_run, best_fitness,
    history and the best weights' path."""
    where = training_device(device)
    with run_lock(Path(cfg.out)):  # one process trains a run folder at a time
        return _train(cfg, resume, progress, where)


def _train(cfg: TrainConfig, resume: bool, progress: bool, where: torch.device) -> dict:
    out, roots = Path(cfg.out), [Path(d) for d in cfg.data]
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    class_ids = dataset_class_ids(roots)
    if cfg.init is not None:
        model = _initial_model(cfg, class_ids)
        model_cfg, class_ids = model.cfg, model.cfg.class_ids
    else:
        model_cfg = cfg.model_config(num_classes=len(class_ids), class_ids=class_ids)
        model = Detector(model_cfg)
    model.to(where)
    opt = torch.optim.SGD(_param_groups(model, cfg.weight_decay), lr=cfg.lr0, momentum=cfg.momentum, nesterov=True)
    training_data = dataset.training_record([(r, f) for r in roots for f in dataset.split_ids(r, "train")])
    samples = DetectionSamples(roots, "train", class_ids, crop=cfg.crop, mosaic=cfg.mosaic, seed=cfg.seed,
                               input_size=model_cfg.input_size)
    initial = {} if cfg.init is None else {
        "initial_weights": {"path": cfg.init, "sha256": hashlib.sha256(Path(cfg.init).read_bytes()).hexdigest()}}
    for root in roots:
        if not dataset.split_ids(root, "val"):
            raise dataset.DatasetError(f"{root} has no validation frames; make more frames or change --splits")
    iters = cfg.iters or max(1, math.ceil(len(samples) / cfg.batch))
    write_json_atomic(out / "train_config.json", cfg.to_dict())
    loss_fn = (YOLOXLoss(model_cfg.num_classes, model_cfg.strides, model_cfg.box_decode) if model_cfg.yolox_head
               else DetectionLoss(model_cfg))
    total_iters, warmup = cfg.epochs * iters, max(1, int(cfg.warmup_epochs * iters))

    def lr_at(step: int) -> float:  # cosine from lr0 to lr0 * lrf, after a linear warmup
        lr = cfg.lr0 * (cfg.lrf + (1 - cfg.lrf) * 0.5 * (1 + math.cos(math.pi * step / total_iters)))
        return lr * ((step + 1) / warmup) if step < warmup else lr

    def batch_loss():
        images, targets = samples.batch(cfg.batch, cfg.pairs)
        images, targets = images.to(where), targets.to(where)
        return loss_fn(model(images, targets.small_prior()), targets)

    def evaluate(epoch: int) -> tuple[dict, float]:
        metrics = validate(model, roots, "val", cfg.val_frames)
        return metrics, 0.1 * metrics["map50"] + 0.9 * metrics["map50_95"]

    def save_best(epoch: int, metrics: dict) -> None:
        save_weights(model, out / "best.pt", {"epoch": epoch + 1, **metrics, "train_config": cfg.to_dict(),
                                              "training_data": training_data, **initial})

    history, best = fit(out, cfg.to_dict(), model, opt, samples.rng, epochs=cfg.epochs, iters=iters, lr_at=lr_at,
                        batch_loss=batch_loss, evaluate=evaluate, keep=lambda fitness, best: fitness > best,
                        save_best=save_best, losses=("box", "cls", "dfl", "obj", "bd", "grasp", "cons"),
                        metrics=("map50", "map50_95", "ap_small", "ap_rho_small"), desc=cfg.model, resume=resume,
                        patience=cfg.patience, progress=progress)
    return {"epochs_run": len(history), "best_fitness": best, "history": history, "weights": str(out / "best.pt")}
