"""Box-prompted instance segmentation without learned weights (stands in for SAM in S2).

Inside the box, pixels standing above the local support surface (from depth) seed the
foreground; GrabCut on the RGB refines it.  The support height is the depth of the box's
border ring (the median of its farthest half).
"""

from __future__ import annotations

import cv2
import numpy as np

from binpick.sim.errors import NoGraspError


def box_mask(rgb: np.ndarray, depth: np.ndarray, box, min_height: float = 0.0008, iterations: int = 3) -> np.ndarray:
    """(H, W) bool mask of the object in `box` (x0, y0, x1, y1 px).  min_height: metres above support."""
    H, W = depth.shape
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
    if x1 - x0 < 2 or y1 - y0 < 2:
        raise NoGraspError(f"box {box} is empty inside a {W}x{H} image")
    pad = 2
    X0, Y0, X1, Y1 = max(x0 - pad, 0), max(y0 - pad, 0), min(x1 + pad, W), min(y1 + pad, H)
    d = depth[Y0:Y1, X0:X1].astype(np.float64)
    valid = np.isfinite(d) & (d > 0)
    ring = np.zeros_like(valid)
    ring[[0, -1], :] = True
    ring[:, [0, -1]] = True
    ring_depths = np.sort(d[ring & valid])
    if ring_depths.size == 0:
        raise NoGraspError("no valid depth around the box")
    support = float(np.median(ring_depths[ring_depths.size // 2:]))
    fg = valid & (d < support - min_height)
    gc = np.full(d.shape, cv2.GC_BGD, np.uint8)
    inner = (slice(y0 - Y0, y1 - Y0), slice(x0 - X0, x1 - X0))
    gc[inner] = cv2.GC_PR_BGD
    gc[fg] = cv2.GC_PR_FGD
    core = cv2.erode(fg.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    gc[core] = cv2.GC_FGD
    out = np.zeros((H, W), bool)
    if not fg.any():
        return out
    crop = np.ascontiguousarray(rgb[Y0:Y1, X0:X1, ::-1])
    cv2.setRNGSeed(0)  # GrabCut's k-means draws from OpenCV's global generator: the same input, the same mask
    try:
        cv2.grabCut(crop, gc, None, np.zeros((1, 65)), np.zeros((1, 65)), iterations, cv2.GC_INIT_WITH_MASK)
        sel = (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)
    except cv2.error:  # GrabCut needs both classes; fall back to the depth foreground
        sel = fg
    out[Y0:Y1, X0:X1] = sel
    return out


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0
