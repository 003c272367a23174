"""Weights files of binpick's networks: {"format", "config", "state_dict", "extra"} saved with
torch.save in half precision (a nano model near 6 MB), read with torch.load(weights_only=True).

Formats: "binpick-yolo-1" (the YOLO family, detector.yolo) and "binpick-msgd-1" (S4's grasp-
rectangle detector, detector.msgd); each network class names its format in WEIGHTS_FORMAT.
"""

from __future__ import annotations

import hashlib
import io
import platform
import warnings
from pathlib import Path

import torch
from torch import nn

from binpick.sim.errors import WeightsError

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
YOLO, MSGD = "binpick-yolo-1", "binpick-msgd-1"


def _builders() -> dict:
    from binpick.detector.msgd.config import MSGDConfig
    from binpick.detector.msgd.model import MSGD as MSGDNet
    from binpick.detector.yolo.config import ModelConfig
    from binpick.detector.yolo.model import Detector

    return {YOLO: lambda c: Detector(ModelConfig.from_dict(c)), MSGD: lambda c: MSGDNet(MSGDConfig.from_dict(c))}


def trained_on(model: nn.Module) -> dict:
    """Where a network is being trained: its parameters' device (cpu, cuda), that device's name, torch's version."""
    device = next(model.parameters()).device
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else (platform.processor()
                                                                            or platform.machine())
    return {"device": device.type, "device_name": str(name), "torch": str(torch.__version__)}  # plain str: weights_only


def save_weights(model: nn.Module, path: Path, extra: dict | None = None) -> None:
    """Write a network (with .cfg and WEIGHTS_FORMAT) and `extra` (how it was trained; where, `trained_on`, is
    added) to `path`."""
    extra = {**(extra or {}), "trained_on": trained_on(model)}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().half() if v.is_floating_point() else v.detach().cpu().clone()
             for k, v in model.state_dict().items()}
    tmp = path.with_name(path.name + ".tmp")  # whole or not at all
    torch.save({"format": model.WEIGHTS_FORMAT, "config": model.cfg.to_dict(), "state_dict": state,
                "extra": extra}, tmp)
    tmp.replace(path)


def load_weights(path: Path, kind: str = YOLO) -> nn.Module:
    """The network of format `kind` a weights file describes, in eval mode, with `weights_extra` and
    `weights_sha256` (the file's SHA-256, hex: which file made a run's rows); a missing, foreign, corrupt or
    other-kind file is a ValueError."""
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"no weights at {path}; train them with `binpick train` (see README)")
    try:
        with warnings.catch_warnings():  # torch warns about foreign pickles before refusing them: one line only
            warnings.simplefilter("ignore")
            data = path.read_bytes()
            blob = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises several types for a damaged file
        raise WeightsError(f"{path} is not a readable weights file ({type(e).__name__})") from None
    builders = _builders()
    if not isinstance(blob, dict) or blob.get("format") not in builders:
        raise WeightsError(f"{path} is not a binpick detector weights file (formats {', '.join(builders)})")
    if blob["format"] != kind:
        raise WeightsError(f"{path} holds a {blob['format']} network, not a {kind} one")
    bad = [k for k, v in blob.get("state_dict", {}).items() if torch.is_tensor(v) and v.is_floating_point()
           and not bool(torch.isfinite(v).all())]
    if bad:
        raise WeightsError(f"{path} holds non-finite weights ({len(bad)} tensors, e.g. {bad[0]}): a diverged training; "
                           "use an earlier checkpoint")
    missing = [k for k in ("config", "state_dict") if k not in blob]
    if missing:
        raise WeightsError(f"{path} has no {' and no '.join(missing)}: not a complete weights file")
    try:
        model = builders[kind](blob["config"])
        model.load_state_dict(blob["state_dict"])
    except (RuntimeError, TypeError, ValueError) as e:
        raise WeightsError(f"{path} does not fit its own config: {str(e).splitlines()[0]}") from None
    model.weights_extra = blob.get("extra", {})  # how it was trained: epoch, metrics, train_config
    model.weights_sha256 = hashlib.sha256(data).hexdigest()
    return model.eval()
