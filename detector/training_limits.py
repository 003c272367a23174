"""Bounds of the training options of both trainers (no torch: `binpick` checks them while parsing)."""

from __future__ import annotations

from binpick.sim.errors import ConfigError

TRAINING_LIMITS = {"epochs": (1, 10_000), "batch": (1, 1024), "crop": (64, 2048), "iters": (1, 1_000_000),
                   "val_frames": (1, 1_000_000), "folds": (0, 20), "pairs": (0, 512)}
CLI_NAMES = {"crop": "--imgsz", "val_frames": "--val-frames"}  # the option of a field where it differs


def check_training_options(config) -> None:
    """Every bounded field of a training config in TRAINING_LIMITS (None: left out), crop a multiple of 32."""
    for name, (low, high) in TRAINING_LIMITS.items():
        value = getattr(config, name, None)
        if value is not None and not low <= value <= high:
            raise ConfigError(f"{CLI_NAMES.get(name, '--' + name)} must be {low}-{high:,}, got {value:,}")
    if config.crop % 32:
        raise ConfigError(f"--imgsz must be a multiple of 32, got {config.crop}")
