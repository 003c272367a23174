"""MSGD weights files: {"format", "config", "state_dict", "extra"}, half precision on disk,
read with torch.load(weights_only=True)."""

from __future__ import annotations

from pathlib import Path

import torch

from detector.msgd.config import MSGDConfig
from detector.msgd.model import MSGD

FORMAT = "binpick-msgd-1"


def save_weights(model: MSGD, path: Path, extra: dict | None = None) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().half() if v.is_floating_point() else v.detach().clone()
             for k, v in model.state_dict().items()}
    torch.save({"format": FORMAT, "config": model.cfg.to_dict(), "state_dict": state, "extra": extra or {}}, path)


def load_weights(path: Path) -> MSGD:
    """The model a weights file describes; a missing, foreign or corrupt file is a ValueError."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no weights at {path}; train them with `binpick train --model msgd` (see README)")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises several types for a damaged file
        raise ValueError(f"{path} is not a readable weights file ({type(e).__name__})") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{path} is not a binpick msgd weights file (format {FORMAT})")
    try:
        model = MSGD(MSGDConfig.from_dict(blob["config"]))
        model.load_state_dict(blob["state_dict"])
    except (RuntimeError, TypeError, ValueError) as e:
        raise ValueError(f"{path} does not fit its own config: {str(e).splitlines()[0]}") from None
    model.weights_extra = blob.get("extra", {})
    return model.eval()
