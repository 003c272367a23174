"""MP4 recording of a trial from a viewing camera (cv2.VideoWriter, mp4v)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

VIDEO_FPS = 25  # frames per simulated second: plays back in real time


class TrialVideo:
    """Called after every control step; keeps one rendered frame per 1/VIDEO_FPS simulated seconds.

    The file is written to a temporary name and moved into place on close, so a killed
    run never leaves a truncated video under the final name."""

    def __init__(self, scene, path: Path, camera: str = "view") -> None:
        self.scene, self.path, self.camera = scene, Path(path), camera
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_suffix(".part.mp4")
        cfg = scene.config
        self.writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), VIDEO_FPS,
                                      (cfg.width, cfg.height))
        if not self.writer.isOpened():
            raise RuntimeError(f"cannot write video {self._tmp}")
        self._next_t = -np.inf
        self.frames = 0

    def __call__(self) -> None:
        t = float(self.scene.data.time)
        if t + 1e-9 < self._next_t:
            return
        self._next_t = t + 1.0 / VIDEO_FPS
        rgb = self.scene.renderer.rgb(self.camera)
        self.writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        self.writer.release()
        self._tmp.replace(self.path)
