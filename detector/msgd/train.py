"""`binpick train --model msgd`: AdamW on 320 px crops with flips, a checkpoint every epoch
(`--resume`), Cornell accuracy on held-out frames each epoch, CSV log and PNG plot.

Without folds the datasets' train splits train and their val splits validate, and the best
epoch's weights are kept.  With `folds` (S4's 5-fold cross-validation) one fold of all their
frames is held out (image-wise or object-wise), the last epoch's weights are kept (nothing is
chosen on the held-out fold), and `fold.json` holds their Cornell accuracy on the whole fold,
with S4's sweeps (the epochs' log shows the first `val_frames` of it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import torch

from binpick.detector import dataset
from binpick.detector.evaluation import cornell_accuracy
from binpick.detector.msgd.anchors import anchor_groups
from binpick.detector.msgd.config import MSGDConfig
from binpick.detector.msgd.data import SPLIT_BY, RectSamples, folds
from binpick.detector.msgd.infer import predict
from binpick.detector.msgd.loss import MSGDLoss
from binpick.detector.msgd.model import MSGD
from binpick.detector.training_limits import check_training_options
from binpick.detector.training_run import fit, training_device
from binpick.detector.weights_file import save_weights
from binpick.sim.errors import ConfigError
from binpick.sim.files import run_lock, write_json_atomic


@dataclass(frozen=True, kw_only=True)
class MSGDTrainConfig:
    """msgd: MSGDConfig fields to change (the ablation: background=false, top_down=false, rgbd=false).
    folds, fold, split_by: cross-validation (folds 0: the datasets' own splits)."""

    data: tuple[str, ...]
    out: str
    msgd: dict = dataclasses.field(default_factory=dict)
    epochs: int = 10
    iters: int = 60
    batch: int = 8
    crop: int = 320
    lr: float = 1e-3
    weight_decay: float = 1e-4
    folds: int = 0
    fold: int = 0
    split_by: str = "image"
    val_frames: int = 60
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "data", tuple(str(d) for d in ([self.data] if isinstance(self.data, str)
                                                                else self.data)))
        self.model_config()
        check_training_options(self)
        if self.split_by not in SPLIT_BY:
            raise ConfigError(f"unknown split_by {self.split_by!r}; valid: {', '.join(SPLIT_BY)}")
        if self.folds == 1:
            raise ConfigError("--folds must be 0 (the datasets' splits) or 2 or more, got 1")
        if self.folds and not 0 <= self.fold < self.folds:
            raise ConfigError(f"--fold must be 0-{self.folds - 1} (--folds {self.folds}), got {self.fold}")

    def model_config(self) -> MSGDConfig:
        valid = {f.name for f in dataclasses.fields(MSGDConfig)}
        unknown = set(self.msgd) - valid
        if unknown:
            raise ConfigError(f"unknown msgd option {sorted(unknown)[0]!r}; valid: {', '.join(sorted(valid))}")
        return MSGDConfig(**self.msgd)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def cornell_on(model: MSGD, frames: list[tuple[Path, str]]) -> dict:
    """Top-1 Cornell accuracy (and S4's sweeps) of the model on whole frames."""
    preds, gts = [], []
    for root, fid in frames:
        frame = dataset.load_frame(root, fid)  # carries its labeled parts
        r = predict(model, frame.rgb, frame.depth, top=1)
        preds.append(dataset.rectangle_corners(r.rects[0, :2], float(r.rects[0, 4]), float(r.rects[0, 2]),
                                               float(r.rects[0, 3])) if len(r.rects) else None)
        gts.append([rect for lab in frame.labels for rect in dataset.grasp_rectangles(lab, frame.K)])
    return cornell_accuracy(preds, gts)


def train_msgd(cfg: MSGDTrainConfig, resume: bool = False, progress: bool = True, device: str = "cpu") -> dict:
    """Train (or continue) the run cfg.out on `device` (cpu, cuda, cuda:N; as detector.yolo.train.train)."""
    where = training_device(device)
    with run_lock(Path(cfg.out)):  # one process trains a run folder at a time
        return _train_msgd(cfg, resume, progress, where)


def _train_msgd(cfg: MSGDTrainConfig, resume: bool, progress: bool, where: torch.device) -> dict:
    out, roots = Path(cfg.out), [Path(d) for d in cfg.data]
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    model_cfg = cfg.model_config()
    if cfg.folds:
        train_frames, held_out = folds(roots, cfg.folds, cfg.fold, cfg.split_by, cfg.seed)
    else:
        train_frames = [(r, f) for r in roots for f in dataset.split_ids(r, "train")]
        held_out = [(r, f) for r in roots for f in dataset.split_ids(r, "val")]
    if not held_out:
        raise dataset.DatasetError("no held-out frames to validate on; make more frames or change --splits")
    val_frames = held_out[:cfg.val_frames]  # each epoch; a fold's whole held-out set at its end
    samples = RectSamples(train_frames, model_cfg.rgbd, cfg.crop, cfg.seed)
    model = MSGD(model_cfg).to(where)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    write_json_atomic(out / "train_config.json", cfg.to_dict())
    loss_fn = MSGDLoss(model_cfg)
    total = cfg.epochs * cfg.iters
    with torch.no_grad():
        probe = torch.zeros(1, 4 if model_cfg.rgbd else 3, cfg.crop, cfg.crop, device=where)
        shapes = [m.shape[2:] for m in model.eval()(probe)]
    groups = anchor_groups(shapes, (cfg.crop, cfg.crop), model_cfg).to(where)
    last = {}  # the last validation's full result (best.pt records all of it)

    def batch_loss():
        images, rects = samples.batch(cfg.batch)
        return loss_fn(model(images.to(where)), groups, [r.to(where) for r in rects])

    def evaluate(epoch: int) -> tuple[dict, float]:
        last.update(cornell_on(model, val_frames))
        return {"cornell_accuracy": last["cornell_accuracy"]}, last["cornell_accuracy"]

    def save_best(epoch: int, metrics: dict) -> None:
        save_weights(model, out / "best.pt", {"epoch": epoch + 1, **last, "train_config": cfg.to_dict(),
                                              "training_data": dataset.training_record(train_frames)})

    # Folds keep the last epoch (nothing chosen on the test); otherwise the best, the later on a tie.
    history, best = fit(out, cfg.to_dict(), model, opt, samples.rng, epochs=cfg.epochs, iters=cfg.iters,
                        lr_at=lambda step: cfg.lr * (0.01 + 0.99 * 0.5 * (1 + math.cos(math.pi * step / total))),
                        batch_loss=batch_loss, evaluate=evaluate,
                        keep=lambda fitness, best: bool(cfg.folds) or fitness >= best, save_best=save_best,
                        losses=("grasp", "background", "box"), metrics=("cornell_accuracy",), desc="msgd",
                        resume=resume, progress=progress)
    if cfg.folds and history and history[-1]["epoch"] == cfg.epochs and not (out / "fold.json").exists():
        whole = cornell_on(model, held_out)
        write_json_atomic(out / "fold.json", {"fold": cfg.fold, "folds": cfg.folds, "split_by": cfg.split_by,
                                              "test_frames": len(held_out), **whole})
    return {"epochs_run": len(history), "best": best, "history": history, "weights": str(out / "best.pt")}
