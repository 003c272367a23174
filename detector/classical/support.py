"""The support surface (tray floor, table) under the parts: a RANSAC plane fit on the depth cloud."""

from __future__ import annotations

import cv2
import numba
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
    counts = _inlier_counts(pts, a, normals, fine, tol)
    best = int(np.argmax(counts))  # the first of the largest sets
    n, d = normals[best], -float(normals[best] @ a[best])
    inliers = pts[np.abs(pts @ n + d) < tol]
    centroid = inliers.mean(axis=0)  # refine by least squares on the inliers
    _, _, vt = np.linalg.svd(inliers - centroid, full_matrices=False)  # U of N x N would cost 100 ms
    n = vt[-1]
    if n @ (frame.T_world_camera[:3, 3] - centroid) < 0:
        n = -n
    return n, -float(n @ centroid)


def height_map(frame: Observation, plane: tuple[np.ndarray, float], missing: float = np.nan) -> np.ndarray:
    """(H, W) float height of every pixel's surface above the plane, m (`missing` without depth).

    With p_world = R z ray(u, v) + t: height = z (R^T n . ray) + (n . t + d), one multiply-add
    per pixel."""
    H, W = frame.shape
    K, R, t = frame.K, frame.T_world_camera[:3, :3], frame.T_world_camera[:3, 3]
    n, d = plane
    n_cam = R.T @ n
    along_u = n_cam[0] * (np.arange(W) - K[0, 2]) / K[0, 0]
    along_v = n_cam[1] * (np.arange(H) - K[1, 2]) / K[1, 1]
    return _heights(frame.depth, along_u, along_v, float(n_cam[2]), float(n @ t) + d, float(missing))


@numba.njit(cache=True, nogil=True)
def _heights(depth, along_u, along_v, along_z, offset, missing):
    """height_map's per-pixel multiply-add: (along_v[r] + along_u[c] + along_z) z + offset where the (H, W) depth
    z has a reading, else `missing`."""
    out = np.empty(depth.shape)
    for r in range(depth.shape[0]):
        for c in range(depth.shape[1]):
            z = np.float64(depth[r, c])
            out[r, c] = z * (along_v[r] + along_u[c] + along_z) + offset if np.isfinite(z) and z > 0 else missing
    return out


@numba.njit(cache=True, nogil=True)
def _inlier_counts(points, anchors, normals, fine, tol):
    """For each plane hypothesis i (through anchors (I, 3) with unit normals (I, 3)), how many of the (N, 3)
    points lie within tol (m) of it; -1 where fine[i] is False (three points in a line, no normal)."""
    counts = np.full(anchors.shape[0], -1)
    for i in range(anchors.shape[0]):
        if not fine[i]:
            continue
        ax, ay, az = anchors[i, 0], anchors[i, 1], anchors[i, 2]
        nx, ny, nz = normals[i, 0], normals[i, 1], normals[i, 2]
        inside = 0
        for j in range(points.shape[0]):
            if abs((points[j, 0] - ax) * nx + (points[j, 1] - ay) * ny + (points[j, 2] - az) * nz) < tol:
                inside += 1
        counts[i] = inside
    return counts


def mask_bounds(mask: np.ndarray, within: tuple[slice, slice] | None = None) -> tuple[int, int, int, int]:
    """cv2.boundingRect of a (H, W) bool mask, x, y, w, h px (all 0 for an empty mask), reading only the image
    window `within` (rows, columns slices) where it is known to hold every pixel of the mask."""
    if within is None:
        return cv2.boundingRect(np.ascontiguousarray(mask).view(np.uint8))
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(mask[within]).view(np.uint8))
    return (x + (within[1].start or 0), y + (within[0].start or 0), w, h) if w else (0, 0, 0, 0)


def filled_window(mask: np.ndarray, depth: np.ndarray,
                  within: tuple[slice, slice] | None = None) -> tuple[np.ndarray, tuple[slice, slice]]:
    """A part's mask with every hole that is only missing depth filled, in its box one pixel wider on every side
    (clipped to the image): a sensor's dropouts (at depth edges, on shiny steel) leave holes in a part's mask that
    are not the part's own (a washer's hole shows the floor below it, with depth).  The holes filled lie inside
    the mask's box.  mask: (H, W) bool, not empty; depth: (H, W) m, 0 or non-finite where missing; within: the
    image window holding every pixel of the mask, as for mask_bounds (None: anywhere).  Returns the filled
    window's mask (h, w) bool and the window, (rows, columns) slices of the image."""
    x, y, w, h = mask_bounds(mask, within)
    if not w:
        raise NoGraspError("an empty mask has no box to fill holes in")
    H, W = mask.shape
    window = slice(max(y - 1, 0), min(y + h + 1, H)), slice(max(x - 1, 0), min(x + w + 1, W))
    box = mask[window].copy()
    n, labels = cv2.connectedComponents((~box).astype(np.uint8), connectivity=4)  # label 0: the mask itself
    sub = depth[window]
    with_depth = np.bincount(labels.ravel(), weights=(np.isfinite(sub) & (sub > 0)).ravel(), minlength=n)
    dropout = with_depth == 0  # regions without a single depth reading
    dropout[0] = False
    dropout[np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])] = False  # the part's outside
    box |= dropout[labels]
    return box, window
