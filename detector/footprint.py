"""Where the fingers land: the highest surface under each finger's column, from depth alone.

A finger column is the world rectangle a finger sweeps on its way down, beside the
grasp centre along the jaw axis.  Depth pixels are lifted to world points and kept
where their (x, y) fall inside the rectangle, so tray walls seen in perspective count
where they really stand.
"""

from __future__ import annotations

import numpy as np

from binpick.sim.camera import backproject, project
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

    Each column keeps the pixels of its own window (the bounding box of its prism, COLUMN_HEIGHT tall, in the
    image), as one column alone would; the depth of the windows' union is lifted to world points once."""
    up = np.array([0.0, 0.0, 1.0]) if approach is None else -np.asarray(approach, dtype=float)
    H, W = frame.shape
    side_axes = _cross(up, jaws)  # (A, 3)
    signs = np.array(SIGNS)[None, :, None, None]
    along = np.array([inner, inner, outer, outer])[None, None, :, None]
    across_ = np.array([-across / 2, across / 2, -across / 2, across / 2])[None, None, :, None]
    feet = centre + signs * along * jaws[:, None, None, :] + across_ * side_axes[:, None, None, :]  # (A, 2, 4, 3)
    corners = np.concatenate([feet, feet + COLUMN_HEIGHT * up], axis=2).reshape(-1, 3)
    uv, _ = project(corners, frame.K, frame.T_world_camera)
    uv = uv.reshape(-1, 8, 2)  # the image corners of each column's prism, (A * 2, 8, 2)
    lo, hi = np.floor(uv.min(axis=1)).astype(int), np.ceil(uv.max(axis=1)).astype(int)
    windows = [(max(a, 0), max(b, 0), min(c, W - 1), min(d, H - 1)) for (a, b), (c, d) in zip(lo, hi, strict=True)]
    tops = np.full((len(jaws), 2), -np.inf)
    seen = [w for w in windows if w[2] >= w[0] and w[3] >= w[1]]
    if not seen:
        return tops
    U0, V0 = min(w[0] for w in seen), min(w[1] for w in seen)
    U1, V1 = max(w[2] for w in seen), max(w[3] for w in seen)
    covered = np.zeros((V1 - V0 + 1, U1 - U0 + 1), bool)  # the pixels of some window: the union's box, less the
    for u0, v0, u1, v1 in seen:  # corners no column reaches (the middle, between one jaw's two fingers)
        covered[v0 - V0:v1 - V0 + 1, u0 - U0:u1 - U0 + 1] = True
    depth = frame.depth[V0:V1 + 1, U0:U1 + 1]
    ok = covered & np.isfinite(depth) & (depth > 0)
    vv, uu = np.nonzero(ok)  # in raster order
    vv, uu = vv + V0, uu + U0
    depth = depth[ok]
    point_of_pixel = np.full(ok.shape, -1)  # the union window's pixels -> their point's index (-1: no depth)
    point_of_pixel[ok] = np.arange(uu.size)
    pts = backproject(np.column_stack([uu, vv]), depth, frame.K, frame.T_world_camera)
    if approach is None:  # in the horizontal plane, as the recorded rows were computed
        rel, heights = np.column_stack([pts[:, 0] - centre[0], pts[:, 1] - centre[1]]), pts[:, 2]
    else:
        rel, heights = pts - centre, pts @ up
    for a, (jaw, side_axis) in enumerate(zip(jaws, side_axes, strict=True)):
        jaw_, side_ = (jaw[:2], side_axis[:2]) if approach is None else (jaw, side_axis)
        along, side = rel @ jaw_, np.abs(rel @ side_)
        for s, sign in enumerate(SIGNS):
            u0, v0, u1, v1 = windows[2 * a + s]
            if u1 < u0 or v1 < v0:  # outside the image
                continue
            in_window = point_of_pixel[v0 - V0:v1 - V0 + 1, u0 - U0:u1 - U0 + 1].ravel()  # in raster order
            in_window = in_window[in_window >= 0]
            signed = sign * along[in_window]
            inside = (signed >= inner) & (signed <= outer) & (side[in_window] <= across / 2)
            if inside.any():
                tops[a, s] = top_quantile(heights[in_window[inside]])
    return tops


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.cross of a (3,) with each row of b (N, 3), the same products and differences, without its overhead."""
    return np.column_stack([a[1] * b[:, 2] - a[2] * b[:, 1], a[2] * b[:, 0] - a[0] * b[:, 2],
                            a[0] * b[:, 1] - a[1] * b[:, 0]])


def top_quantile(values: np.ndarray) -> float:
    """np.percentile(values, TOP_QUANTILE) of a non-empty finite (N,) array, bit for bit (its linear method: the
    two order statistics about (N - 1) q, interpolated as numpy does), at a tenth of its call overhead."""
    virtual = (values.size - 1) * (TOP_QUANTILE / 100)
    lo = int(np.floor(virtual))
    hi = min(lo + 1, values.size - 1)
    ordered = np.partition(values, (lo, hi))
    a, b, gamma = ordered[lo], ordered[hi], virtual - lo
    return float(b - (b - a) * (1 - gamma) if gamma >= 0.5 else a + (b - a) * gamma)
