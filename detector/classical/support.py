"""The support surface (tray floor, table) under the parts: a RANSAC plane fit on the depth cloud."""

from __future__ import annotations

import cv2
import numpy as np

from binpick.sim.camera import backproject
from binpick.sim.errors import NoGraspError
from binpick.sim.observation import Observation


def fit_support_plane(frame: Observation, samples: int = 3000, iterations: int = 100, tol: float = 0.0008,
                      seed: int = 0) -> tuple[np.ndarray, float]:
    """Plane (n, d) with n . p + d = 0 and n pointing towards the camera, fitted to the largest
    planar set of depth points (world frame).  tol: inlier distance, m."""
    H, W = frame.shape
    rng = np.random.default_rng(seed)
    valid = np.flatnonzero(np.isfinite(frame.depth) & (frame.depth > 0))  # raster order
    if valid.size < 3:
        raise NoGraspError("the frame has no depth to fit a support plane to")
    vv, uu = np.divmod(valid[rng.choice(valid.size, size=min(samples, valid.size), replace=False)], W)
    pts = backproject(np.column_stack([uu, vv]), frame.depth[vv, uu], frame.K, frame.T_world_camera)
    triples = pts[np.array([rng.choice(len(pts), 3, replace=False) for _ in range(iterations)])]  # (I, 3, 3)
    a, b, c = triples[:, 0], triples[:, 1], triples[:, 2]
    normals = np.cross(b - a, c - a)
    norms = np.array([np.linalg.norm(n) for n in normals])
    fine = norms >= 1e-12
    if not fine.any():
        raise NoGraspError("the frame's depth points are all in a line: no support plane")
    normals[fine] /= norms[fine, None]
    # Inliers of every hypothesis at once: one (N, 3) @ (3, 1) product per hypothesis, as a loop would take them
    # (the differences formed coordinate by coordinate: broadcasting over rows of 3 costs 5x the arithmetic).
    offsets = np.empty((iterations, len(pts), 3))
    for k in range(3):
        np.subtract(pts[None, :, k], a[:, k, None], out=offsets[..., k])
    distances = offsets @ normals[:, :, None]  # (I, N, 1)
    counts = np.where(fine, (np.abs(distances[..., 0]) < tol).sum(axis=1), -1)
    best = int(np.argmax(counts))  # the first of the largest sets
    n, d = normals[best], -float(normals[best] @ a[best])
    inliers = pts[np.abs(pts @ n + d) < tol]
    centroid = inliers.mean(axis=0)  # refine by least squares on the inliers
    _, _, vt = np.linalg.svd(inliers - centroid, full_matrices=False)  # U of N x N would cost 100 ms
    n = vt[-1]
    if n @ (frame.T_world_camera[:3, 3] - centroid) < 0:
        n = -n
    return n, -float(n @ centroid)


def height_map(frame: Observation, plane: tuple[np.ndarray, float]) -> np.ndarray:
    """(H, W) float height of every pixel's surface above the plane, m (NaN without depth).

    With p_world = R z ray(u, v) + t: height = z (R^T n . ray) + (n . t + d), one multiply-add
    per pixel."""
    H, W = frame.shape
    K, R, t = frame.K, frame.T_world_camera[:3, :3], frame.T_world_camera[:3, 3]
    n, d = plane
    n_cam = R.T @ n
    along_u = n_cam[0] * (np.arange(W) - K[0, 2]) / K[0, 0]
    along_v = n_cam[1] * (np.arange(H) - K[1, 2]) / K[1, 1]
    slope = along_v[:, None] + along_u[None, :] + n_cam[2]  # (R^T n) . ray per pixel
    depth = frame.depth.astype(np.float64)
    ok = np.isfinite(depth) & (depth > 0)
    return np.where(ok, depth * slope + (float(n @ t) + d), np.nan)


def fill_dropout_holes(mask: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """The mask with every hole that is only missing depth filled: a sensor's dropouts (at depth edges, on
    shiny steel) leave holes in a part's mask that are not the part's own (a washer's hole shows the floor
    below it, with depth).  mask: (H, W) bool; depth: (H, W) m, 0 or non-finite where missing."""
    out = mask.copy()
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(mask).view(np.uint8))
    if not w:
        return out
    H, W = mask.shape  # a hole lies inside the mask's box: work in it, one pixel wider on every side
    y0, y1, x0, x1 = max(y - 1, 0), min(y + h + 1, H), max(x - 1, 0), min(x + w + 1, W)
    box = out[y0:y1, x0:x1]
    n, labels = cv2.connectedComponents((~box).astype(np.uint8), connectivity=4)  # label 0: the mask itself
    sub = depth[y0:y1, x0:x1]
    with_depth = np.bincount(labels.ravel(), weights=(np.isfinite(sub) & (sub > 0)).ravel(), minlength=n)
    dropout = with_depth == 0  # regions without a single depth reading
    dropout[0] = False
    dropout[np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])] = False  # the part's outside
    box |= dropout[labels]
    return out
