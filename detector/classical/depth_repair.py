"""Depth repair inside a box by fast marching (Telea), as S1 repairs lost depth in the grasp region."""

from __future__ import annotations

import cv2
import numpy as np

from binpick.sim.errors import NoGraspError


def missing_depth(depth: np.ndarray) -> np.ndarray:
    """Boolean mask of pixels without depth (0, negative or non-finite)."""
    return ~np.isfinite(depth) | (depth <= 0)


def repair_depth(depth: np.ndarray, box=None, radius: int = 3) -> np.ndarray:
    """A copy of `depth` (H, W) float metres with missing pixels inside `box` (x0, y0, x1, y1;
    None = whole image) filled by cv2.inpaint(INPAINT_TELEA) on float32 depth."""
    out = np.array(depth, dtype=np.float32, copy=True)
    H, W = out.shape
    x0, y0, x1, y1 = (0, 0, W, H) if box is None else (int(round(v)) for v in box)
    x0, y0, x1, y1 = max(x0 - radius, 0), max(y0 - radius, 0), min(x1 + radius, W), min(y1 + radius, H)
    crop = out[y0:y1, x0:x1]
    holes = missing_depth(crop)
    if not holes.any():
        return out
    if holes.all():
        raise NoGraspError("the box holds no valid depth to repair from")
    # Telea's float path misbehaves on values below 1: work in millimetres.
    mm = np.where(holes, 0.0, crop * 1000.0).astype(np.float32)
    repaired = cv2.inpaint(mm, holes.astype(np.uint8), radius, cv2.INPAINT_TELEA)
    crop[holes] = repaired[holes] / 1000.0
    return out
