"""A training run's folder: the checkpoint last.pt (model, optimizer, sampler and torch RNG
states, the run's own state such as epoch and history, and its training config: `--resume`
continues only the same config), log.csv (one row per epoch) and training.png."""

from __future__ import annotations

import csv
import io
import time
import warnings
from pathlib import Path

import numpy as np
import torch

from binpick.sim.errors import ConfigError, WeightsError
from binpick.sim.files import write_bytes_atomic, write_text_atomic


def training_device(name: str) -> torch.device:
    """The device a run trains on: "cpu", "cuda" or "cuda:N" (checked against the GPUs torch sees).  On CUDA,
    cuDNN picks deterministic kernels: the same seed trains the same weights again on the same GPU (a GPU's
    weights differ from the CPU's by floating-point rounding, not by the data they saw: batches are drawn on
    the CPU from the same seeded generator)."""
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError):
        device = None
    if device is None or device.type not in ("cpu", "cuda"):
        raise ConfigError(f"--device must be cpu, cuda or cuda:N, got {name!r}")
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(f"--device {name}: torch sees no CUDA GPU here (torch {torch.__version__}); valid: cpu")
        if (device.index or 0) >= torch.cuda.device_count():
            raise ConfigError(f"--device {name}: torch sees {torch.cuda.device_count()} GPU(s), "
                              f"cuda:0-cuda:{torch.cuda.device_count() - 1}")
        torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark = True, False
    return device


def load_checkpoint(out: Path, train_config: dict, resume: bool, model: torch.nn.Module, optimizer,
                    rng: np.random.Generator) -> dict | None:
    """Restore the run in `out` into model, optimizer, rng and torch's RNG; returns its state
    (None for a new run).  A run without --resume, or with another config, is a ValueError."""
    last = out / "last.pt"
    if not last.exists():
        return None
    if not resume:
        raise WeightsError(f"{out} holds a training run; pass --resume to continue it or use a new --out")
    try:
        with warnings.catch_warnings():  # torch warns about foreign pickles before refusing them: one line only
            warnings.simplefilter("ignore")
            ck = torch.load(last, map_location="cpu", weights_only=True)
        ck["train_config"], ck["model"], ck["optimizer"]  # noqa: B018  (the keys a checkpoint has)
    except Exception as e:  # a torn or foreign file: unpickling, zip or key errors alike
        raise WeightsError(f"{last} is not a readable binpick checkpoint ({type(e).__name__}); delete it to train "
                           "from the start") from None
    if ck["train_config"] != train_config:
        raise WeightsError(f"{out} holds a run with another training config; use a new --out")
    model.load_state_dict(ck["model"])
    optimizer.load_state_dict(ck["optimizer"])
    rng.bit_generator.state = ck["sample_rng"]
    torch.set_rng_state(ck["torch_rng"])
    return ck.get("state") or {k: ck[k] for k in ("epoch", "best", "stale", "history") if k in ck}  # older runs


def save_checkpoint(out: Path, train_config: dict, model: torch.nn.Module, optimizer, rng: np.random.Generator,
                    state: dict) -> None:
    """Write last.pt whole or not at all (a killed run keeps its previous checkpoint)."""
    buffer = io.BytesIO()
    torch.save({"model": model.state_dict(), "optimizer": optimizer.state_dict(), "state": state,
                "train_config": train_config, "sample_rng": rng.bit_generator.state,
                "torch_rng": torch.get_rng_state()}, buffer)
    write_bytes_atomic(out / "last.pt", buffer.getvalue())


def write_training_log(out: Path, history: list[dict], losses: tuple[str, ...], metrics: tuple[str, ...]) -> None:
    """Rows of `history` to out/log.csv; the `losses` and `metrics` columns it has, by epoch, to
    out/training.png (metrics in [0, 1], None drawn as a gap)."""
    text = io.StringIO()
    w = csv.DictWriter(text, fieldnames=list(history[0]))
    w.writeheader()
    w.writerows(history)
    write_text_atomic(out / "log.csv", text.getvalue())
    from binpick.detector.plots import plt

    epochs = [h["epoch"] for h in history]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), dpi=110)
    for k in (k for k in losses if k in history[0]):
        axes[0].plot(epochs, [h[k] for h in history], label=k)
    axes[0].set(xlabel="epoch", ylabel="train loss", title="losses")
    axes[0].legend()
    for k in (k for k in metrics if k in history[0]):
        axes[1].plot(epochs, [np.nan if h[k] is None else h[k] for h in history], label=k)
    axes[1].set(xlabel="epoch", ylabel="held out", ylim=(0, 1.03), title="validation metrics")
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(out / "training.png")
    plt.close(fig)


def fit(out: Path, train_config: dict, model: torch.nn.Module, optimizer, sample_rng: np.random.Generator, *,
        epochs: int, iters: int, lr_at, batch_loss, evaluate, keep, save_best, losses: tuple[str, ...],
        metrics: tuple[str, ...], desc: str, resume: bool, patience: int | None = None,
        progress: bool = True) -> tuple[list[dict], float]:
    """The training loop both detector families plug into: resume from out/last.pt, epochs of `iters`
    batches (learning rate lr_at(step) for every parameter group; batch_loss() -> (loss, {part: value});
    gradients clipped at 10), then evaluate(epoch) -> (metrics row, fitness); keep(fitness, best) says
    whether this epoch's weights become best.pt (save_best(epoch, row) writes them); a checkpoint and the
    log after every epoch; training ends early after `patience` epochs without a better fitness.
    Returns (history: one row per epoch, the best fitness)."""
    start, best, stale, history = 0, -1.0, 0, []
    state = load_checkpoint(out, train_config, resume, model, optimizer, sample_rng)
    if state is not None:
        start, best, stale, history = state["epoch"] + 1, state["best"], state.get("stale", 0), state["history"]
    for epoch in range(start, epochs):
        if patience is not None and stale >= patience:
            break
        model.train()
        t0, sums, lr = time.perf_counter(), {}, 0.0
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=iters, desc=f"{desc} epoch {epoch + 1}/{epochs}", unit="batch")
        for i in range(iters):
            lr = lr_at(epoch * iters + i)
            for g in optimizer.param_groups:
                g["lr"] = lr
            loss, parts = batch_loss()
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            optimizer.step()
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v / iters
            if bar:
                bar.set_postfix({k: f"{v:.3f}" for k, v in parts.items()})
                bar.update(1)
        if bar:
            bar.close()
        row_metrics, fitness = evaluate(epoch)
        row = {"epoch": epoch + 1, "lr": lr, **sums, **row_metrics, "seconds": time.perf_counter() - t0}
        history.append(row)
        if keep(fitness, best):
            best, stale = max(best, fitness), 0
            save_best(epoch, row_metrics)
        else:
            stale += 1
        save_checkpoint(out, train_config, model, optimizer, sample_rng,
                        {"epoch": epoch, "best": best, "stale": stale, "history": history})
        write_training_log(out, history, losses, metrics)
    return history, best
