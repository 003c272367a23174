"""A training run's folder: the checkpoint last.pt (model, optimizer, sampler and torch RNG
states, the run's own state such as epoch and history, and its training config: `--resume`
continues only the same config), log.csv (one row per epoch) and training.png."""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

import numpy as np
import torch

from sim.errors import WeightsError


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
    """Write last.pt atomically (a killed run keeps its previous checkpoint)."""
    torch.save({"model": model.state_dict(), "optimizer": optimizer.state_dict(), "state": state,
                "train_config": train_config, "sample_rng": rng.bit_generator.state,
                "torch_rng": torch.get_rng_state()}, out / "last.tmp")
    (out / "last.tmp").replace(out / "last.pt")


def write_training_log(out: Path, history: list[dict], losses: tuple[str, ...], metrics: tuple[str, ...]) -> None:
    """Rows of `history` to out/log.csv; the `losses` and `metrics` columns it has, by epoch, to
    out/training.png (metrics in [0, 1], None drawn as a gap)."""
    with open(out / "log.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(history[0]))
        w.writeheader()
        w.writerows(history)
    from detector.plots import plt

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
