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

COLUMN_HEIGHT = 0.06  # m: the camera may see a column's contents up to this far above its foot
TOP_QUANTILE = 97.5  # percent: a column's top is this quantile of its heights, robust to depth noise (the
# maximum of a few hundred noisy readings stands ~3 sigma high), still catching a wall that covers 1/40 of it


def column_tops(frame: Observation, centre: np.ndarray, jaw: np.ndarray, inner: float, outer: float,
                across: float, approach: np.ndarray | None = None) -> tuple[float, float]:
    """Highest world z seen inside each of the two finger columns (-inf where none is seen): the
    TOP_QUANTILE of the heights there, so that depth noise does not lift the fingers off the floor.

    centre: (3,) grasp centre, world m.  jaw: (3,) horizontal unit jaw axis.  Each column
    spans [inner, outer] m from the centre along +-jaw and +-across/2 m across it.  approach: (3,) unit
    direction the fingers come in along (None: straight down); a tilted column is swept along it, `jaw` is
    then orthogonal to it, and its "heights" are positions along -approach (world m, as z is for straight down).
    """
    up = np.array([0.0, 0.0, 1.0]) if approach is None else -np.asarray(approach, dtype=float)
    side_axis = np.cross(up, jaw)
    H, W = frame.shape
    tops = []
    for sign in (1.0, -1.0):
        corners = np.array([centre + sign * a * jaw + b * side_axis
                            for a in (inner, outer) for b in (-across / 2, across / 2)])
        corners = np.vstack([corners, corners + COLUMN_HEIGHT * up])
        uv, _ = project(corners, frame.K, frame.T_world_camera)
        u0, v0 = np.floor(uv.min(axis=0)).astype(int)
        u1, v1 = np.ceil(uv.max(axis=0)).astype(int)
        u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, W - 1), min(v1, H - 1)
        if u1 < u0 or v1 < v0:
            tops.append(-np.inf)
            continue
        vv, uu = np.mgrid[v0:v1 + 1, u0:u1 + 1]
        depth = frame.depth[v0:v1 + 1, u0:u1 + 1].ravel()
        ok = np.isfinite(depth) & (depth > 0)
        pts = backproject(np.column_stack([uu.ravel(), vv.ravel()])[ok], depth[ok], frame.K, frame.T_world_camera)
        if approach is None:  # in the horizontal plane, as the recorded rows were computed
            rel, jaw_, side_, heights = pts[:, :2] - centre[:2], jaw[:2], side_axis[:2], pts[:, 2]
        else:
            rel, jaw_, side_, heights = pts - centre, jaw, side_axis, pts @ up
        along, side = sign * rel @ jaw_, rel @ side_
        inside = (along >= inner) & (along <= outer) & (np.abs(side) <= across / 2)
        tops.append(float(np.percentile(heights[inside], TOP_QUANTILE)) if inside.any() else -np.inf)
    return tops[0], tops[1]
