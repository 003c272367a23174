"""Weights files: {"format", "config", "state_dict"} saved with torch.save, read with weights_only=True."""

from __future__ import annotations

from pathlib import Path

import torch

from detector.yolo.config import ModelConfig
from detector.yolo.model import Detector

FORMAT = "binpick-yolo-1"
WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"


def save_weights(model: Detector, path: Path, extra: dict | None = None) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    # Half precision on disk keeps a nano model near 6 MB; loading casts back to float32.
    state = {k: v.detach().half() if v.is_floating_point() else v.detach().clone()
             for k, v in model.state_dict().items()}
    torch.save({"format": FORMAT, "config": model.cfg.to_dict(), "state_dict": state, "extra": extra or {}}, path)


def load_weights(path: Path) -> Detector:
    """The model a weights file describes; a missing, foreign or corrupt file is a ValueError."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no weights at {path}; train them with `binpick train` (see README)")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises several types for a damaged file
        raise ValueError(f"{path} is not a readable weights file ({type(e).__name__})") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{path} is not a binpick detector weights file (format {FORMAT})")
    try:
        model = Detector(ModelConfig.from_dict(blob["config"]))
        model.load_state_dict(blob["state_dict"])
    except (RuntimeError, TypeError, ValueError) as e:
        raise ValueError(f"{path} does not fit its own config: {str(e).splitlines()[0]}") from None
    model.weights_extra = blob.get("extra", {})  # how it was trained: epoch, metrics, train_config
    return model.eval()
