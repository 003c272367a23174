"""ONNX Runtime backend: the same network exported by torch.onnx and run by ONNX Runtime's
CPU provider.  One session per input shape, exported in memory on first use (a few seconds);
outputs equal the torch model's to float rounding.  Needs the `onnx` extra."""

from __future__ import annotations

import io
import warnings

import torch

from binpick.detector.yolo.model import Detector, check_images
from binpick.sim.errors import ConfigError

BACKENDS = ("torch", "onnx")
OPSET = 17


class _Maps(torch.nn.Module):
    def __init__(self, model: Detector) -> None:
        super().__init__()
        self.model = model

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, ...]:
        return tuple(self.model.maps(images))


def export_onnx(model: Detector, shape: tuple[int, int, int, int]) -> bytes:
    """The model as ONNX bytes for input (B, 3, H, W) float; the model is left in eval mode."""
    model.eval()
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(_Maps(model), (torch.zeros(shape),), buffer, dynamo=False, opset_version=OPSET,
                          input_names=["images"], output_names=[f"p{s}" for s in model.cfg.strides])
    model.eval()
    return buffer.getvalue()


class OnnxDetector:
    """Called like a Detector in eval mode: (B, 3, H, W) float -> per-level maps (torch tensors)."""

    def __init__(self, model: Detector, threads: int | None = None) -> None:
        try:
            import onnxruntime
        except ImportError:
            raise ConfigError("the onnx backend needs ONNX Runtime: pip install -e '.[onnx]'") from None
        self._ort, self.model, self.cfg = onnxruntime, model.eval(), model.cfg
        self.threads = threads or torch.get_num_threads()
        self._sessions: dict[tuple[int, ...], object] = {}

    def eval(self) -> OnnxDetector:
        return self

    def __call__(self, images: torch.Tensor) -> list[torch.Tensor]:
        check_images(images)
        shape = tuple(images.shape)
        if shape not in self._sessions:
            options = self._ort.SessionOptions()
            options.intra_op_num_threads = self.threads
            options.inter_op_num_threads = 1
            options.graph_optimization_level = self._ort.GraphOptimizationLevel.ORT_ENABLE_ALL
            self._sessions[shape] = self._ort.InferenceSession(export_onnx(self.model, shape), options,
                                                               providers=["CPUExecutionProvider"])
        outputs = self._sessions[shape].run(None, {"images": images.detach().contiguous().numpy()})
        return [torch.from_numpy(o) for o in outputs]


def runner(model: Detector, backend: str) -> Detector | OnnxDetector:
    """What runs the network: the torch model itself or its ONNX Runtime session."""
    if backend not in BACKENDS:
        raise ConfigError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    return model if backend == "torch" else OnnxDetector(model)
