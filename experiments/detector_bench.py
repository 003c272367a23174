"""`binpick bench --detectors`: size and CPU latency of every detector variant at one image
size, batch 1, in eager torch and in ONNX Runtime (where installed).  Latency does not depend
on the weights, so the networks are built from their configs (random weights)."""

from __future__ import annotations

import importlib.util
import platform
from pathlib import Path

import torch

from detector.yolo.config import ModelConfig, SOEConfig
from detector.yolo.model import Detector
from detector.yolo.profile import profile
from experiments.results import write_json_atomic, write_text_atomic

NUM_CLASSES = 9  # the S0 small-part classes


def variants() -> list[tuple[str, ModelConfig]]:
    """(row label, config): the shipped trio, their s scales, YOLOv8's full-width P2 head, S0 without P2."""
    def cfg(name: str, **kw) -> ModelConfig:
        return ModelConfig.from_name(name, num_classes=NUM_CLASSES, **kw)

    return [("yolov8-n", cfg("yolov8-n")), ("yolov8-p2-n", cfg("yolov8-p2-n")),
            ("yolov8-p2-n, YOLOv8's 64-wide P2 head", cfg("yolov8-p2-n", light_p2_head=False)),
            ("soe-yolov8-n", cfg("soe-yolov8-n")),
            ("soe-yolov8-n, YOLOv8's 64-wide P2 head", cfg("soe-yolov8-n", light_p2_head=False)),
            ("soe-yolov8-n w/o p2", cfg("soe-yolov8-n", soe=SOEConfig(p2=False))),
            ("yolov8-s", cfg("yolov8-s")), ("yolov8-p2-s", cfg("yolov8-p2-s")), ("soe-yolov8-s", cfg("soe-yolov8-s"))]


def bench_detectors(out: Path, height: int = 480, width: int = 640, runs: int = 100, progress: bool = True) -> dict:
    backends = ["torch"] + (["onnx"] if importlib.util.find_spec("onnxruntime") else [])
    rows = []
    items = variants()
    if progress:
        from tqdm import tqdm

        items = tqdm(items, desc="detectors", unit="model")
    for label, cfg in items:
        torch.manual_seed(0)
        model = Detector(cfg).eval()
        row = {"model": label}
        for backend in backends:
            p = profile(model, height, width, runs=runs, backend=backend)
            row.update(params=p["params"], gflops=p["gflops"], threads=p["threads"])
            row[f"{backend}_ms_median"], row[f"{backend}_ms_p95"] = p["latency_ms_median"], p["latency_ms_p95"]
        rows.append(row)
    report = {"machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                          "torch": torch.__version__, "threads": torch.get_num_threads()},
              "input": [height, width], "runs": runs, "rows": rows}
    head = ["model", "params M", "GFLOPs", *(f"{b} ms (median / p95)" for b in backends)]
    lines = [f"# detector latency, {width}x{height}, batch 1, {torch.get_num_threads()} threads, median of {runs}", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lat = [f"{r[f'{b}_ms_median']:.1f} / {r[f'{b}_ms_p95']:.1f}" for b in backends]
        lines.append(f"| {r['model']} | {r['params'] / 1e6:.2f} | {r['gflops']:.2f} | " + " | ".join(lat) + " |")
    report["markdown"] = "\n".join(lines) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "detectors.json", {k: v for k, v in report.items() if k != "markdown"})
    write_text_atomic(out / "detectors.md", report["markdown"])
    return report
