"""Where the fingers land: the highest surface under each finger's column, from depth alone.

A finger column is the world rectangle a finger sweeps on its way down, beside the
grasp centre along the jaw axis.  Depth pixels are lifted to world points and kept
where their (x, y) fall inside the rectangle, so tray walls seen in perspective count
where they really stand.
"""

from __future__ import annotations

import numba
import numpy as np

from binpick.detector.order_statistics import quantile
from binpick.sim.observation import Observation
from binpick.sim.robot import PALM_ABOVE_TIP_M, PALM_M

COLUMN_HEIGHT = 0.06  # m: the camera may see a column's contents up to this far above its foot
TOP_QUANTILE = 97.5  # percent: a column's top is this quantile of its heights, robust to depth noise (the
# maximum of a few hundred noisy readings stands ~3 sigma high), still catching a wall that covers 1/40 of it
SIGNS = (1.0, -1.0)  # the two fingers, along +jaw and -jaw


def column_tops(frame: Observation, centre: np.ndarray, jaw: np.ndarray, inner: float, outer: float,
                across: float, approach: np.ndarray | None = None) -> tuple[float, float]:
    """Highest world z seen inside each of the two finger columns (-inf where none is seen): the
    TOP_QUANTILE of the heights there, so that depth noise does not lift the fingers off the floor.

    centre: (3,) grasp centre, world m.  jaw: (3,) horizontal unit jaw axis.  Each column
    spans [inner, outer] m from the centre along +-jaw and +-across/2 m across it.  approach: (3,) unit
    direction the fingers come in along (None: straight down); a tilted column is swept along it, `jaw` is
    then orthogonal to it, and its "heights" are positions along -approach (world m, as z is for straight down).
    """
    tops = column_tops_many(frame, centre, np.asarray(jaw, dtype=float)[None], inner, outer, across, approach)[0]
    return float(tops[0]), float(tops[1])


def palm_clearance(frame: Observation, centre: np.ndarray, jaw: np.ndarray, centre_height: float,
                   approach: np.ndarray | None = None) -> float:
    """How far the palm's underside, PALM_ABOVE_TIP_M above the fingertips, stays above the highest point under
    its footprint (sim.robot.PALM_M about `centre`, along `jaw`) with the fingertips at centre_height (world z, or
    the height along -approach), m: < 0 where it would meet something on the way down (a carrier wall), +inf
    where nothing is seen under it."""
    top = max(column_tops(frame, centre, jaw, 0.0, PALM_M[0], PALM_M[1], approach=approach))
    return float(centre_height + PALM_ABOVE_TIP_M - top)


def column_tops_many(frame: Observation, centre: np.ndarray, jaws: np.ndarray, inner: float, outer: float,
                     across: float, approach: np.ndarray | None = None) -> np.ndarray:
    """column_tops for several jaw axes about one centre: (A, 2) tops (+jaw finger, -jaw finger) for jaws (A, 3).

    Each column lifts the depth pixels of its own window (the bounding box of its prism, COLUMN_HEIGHT tall, in
    the image) to world points and keeps those inside its rectangle (compiled: _windows, _window_tops)."""
    up = np.array([0.0, 0.0, 1.0]) if approach is None else -np.asarray(approach, dtype=float)
    centre, jaws = np.asarray(centre, dtype=float), np.asarray(jaws, dtype=float)
    side_axes = np.empty_like(jaws)
    side_axes[:, 0] = up[1] * jaws[:, 2] - up[2] * jaws[:, 1]  # up x jaw, as np.cross forms it
    side_axes[:, 1] = up[2] * jaws[:, 0] - up[0] * jaws[:, 2]
    side_axes[:, 2] = up[0] * jaws[:, 1] - up[1] * jaws[:, 0]
    windows = _windows(frame.K, frame.T_world_camera, centre, jaws, side_axes, up, inner, outer, across, *frame.shape)
    tops = np.full((len(jaws), 2), -np.inf)
    _window_tops(frame.depth, frame.K, frame.T_world_camera, centre, windows, jaws, side_axes, up, approach is None,
                 inner, outer, across / 2, tops)
    return tops


@numba.njit(cache=True, nogil=True)
def _windows(K, T_world_camera, centre, jaws, side_axes, up, inner, outer, across, H, W):
    """(2 A, 4) int image windows u0, v0, u1, v1 px (inclusive, clipped to the (H, W) image; u1 < u0 or v1 < v0:
    none) of the columns of jaws (A, 3): each the bounding box of the projections of its prism's 8 corners, its
    4 feet (inner to outer along +-jaw, +-across / 2 along side_axes (A, 3)) and those COLUMN_HEIGHT along up."""
    R, t = T_world_camera[:3, :3], T_world_camera[:3, 3]
    windows = np.empty((2 * jaws.shape[0], 4), np.int64)
    p, cam = np.empty(3), np.empty(3)
    for a in range(jaws.shape[0]):
        for s in range(2):
            sign = SIGNS[s]
            u_lo, v_lo, u_hi, v_hi = np.inf, np.inf, -np.inf, -np.inf
            for corner in range(8):
                along = inner if corner % 4 < 2 else outer
                side = across / 2 if corner % 2 else -across / 2
                lift = COLUMN_HEIGHT if corner >= 4 else 0.0
                for k in range(3):
                    p[k] = centre[k] + sign * along * jaws[a, k] + side * side_axes[a, k] + lift * up[k] - t[k]
                for j in range(3):
                    cam[j] = p[0] * R[0, j] + p[1] * R[1, j] + p[2] * R[2, j]
                u, v = cam[0] / cam[2] * K[0, 0] + K[0, 2], cam[1] / cam[2] * K[1, 1] + K[1, 2]
                u_lo, v_lo, u_hi, v_hi = min(u_lo, u), min(v_lo, v), max(u_hi, u), max(v_hi, v)
            windows[2 * a + s, 0] = max(int(np.floor(u_lo)), 0)
            windows[2 * a + s, 1] = max(int(np.floor(v_lo)), 0)
            windows[2 * a + s, 2] = min(int(np.ceil(u_hi)), W - 1)
            windows[2 * a + s, 3] = min(int(np.ceil(v_hi)), H - 1)
    return windows


@numba.njit(cache=True, nogil=True)
def _window_tops(depth, K, T_world_camera, centre, windows, jaws, side_axes, up, horizontal, inner, outer,
                 half_across, tops):
    """Fill tops (A, 2) with each column's top: windows (2 A, 4) u0, v0, u1, v1 px (inclusive; the +jaw then
    the -jaw finger of each jaw), jaws and side_axes (A, 3), up (3,).  A pixel's world point is
    backproject's (planar depth along the pixel's ray, then T_world_camera); `horizontal`: the rectangle test in
    the horizontal plane and the height its world z (straight down), else both along `up`."""
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    R, t = T_world_camera[:3, :3], T_world_camera[:3, 3]
    largest = 0
    for w in range(windows.shape[0]):
        largest = max(largest, (windows[w, 2] - windows[w, 0] + 1) * (windows[w, 3] - windows[w, 1] + 1))
    heights = np.empty(max(largest, 1))
    for w in range(windows.shape[0]):
        a, sign = w // 2, SIGNS[w % 2]
        u0, v0, u1, v1 = windows[w, 0], windows[w, 1], windows[w, 2], windows[w, 3]
        n = 0
        ray_u = (np.arange(u0, u1 + 1) - cx) / fx  # the pixel's ray per unit planar depth, as backproject's
        for v in range(v0, v1 + 1):
            ray_v = (v - cy) / fy
            for i in range(u1 - u0 + 1):
                z = np.float64(depth[v, u0 + i])
                if not (np.isfinite(z) and z > 0):
                    continue
                x_cam, y_cam = ray_u[i] * z, ray_v * z
                px = R[0, 0] * x_cam + R[0, 1] * y_cam + R[0, 2] * z + t[0]
                py = R[1, 0] * x_cam + R[1, 1] * y_cam + R[1, 2] * z + t[1]
                pz = R[2, 0] * x_cam + R[2, 1] * y_cam + R[2, 2] * z + t[2]
                rx, ry, rz = px - centre[0], py - centre[1], (0.0 if horizontal else pz - centre[2])
                along = rx * jaws[a, 0] + ry * jaws[a, 1] + rz * jaws[a, 2]
                side = abs(rx * side_axes[a, 0] + ry * side_axes[a, 1] + rz * side_axes[a, 2])
                height = pz if horizontal else px * up[0] + py * up[1] + pz * up[2]
                signed = sign * along
                if signed >= inner and signed <= outer and side <= half_across:
                    heights[n] = height
                    n += 1
        if n:
            tops[a, w % 2] = quantile(heights[:n], TOP_QUANTILE)
