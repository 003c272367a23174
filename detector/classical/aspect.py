"""Jaw angle from a box's aspect ratio, S1 Table I ("posture correspondence").

R = H / W of the predicted box.  The table gives R 0.5, 0.6, 0.8, ..., 1.6, 1.8 for
0, 10, 20, ..., 80, 90 degrees; its middle columns are elided in the paper, so values in
between are read off the straight line through the printed points.  Outside 0.5-1.8 the
angle saturates at 0 or 90 degrees.
"""

from __future__ import annotations

import numpy as np

from binpick.sim.errors import NoGraspError

TABLE_R = np.array([0.5, 0.6, 0.8, 1.6, 1.8])
TABLE_DEG = np.array([0.0, 10.0, 20.0, 80.0, 90.0])


def aspect_ratio_angle(box) -> float:
    """Jaw rotation (rad, 0 to pi/2) of a box (x0, y0, x1, y1) by S1 Table I."""
    x0, y0, x1, y1 = box
    w, h = x1 - x0, y1 - y0
    if w <= 0 or h <= 0:
        raise NoGraspError(f"box {box} has no area")
    return float(np.deg2rad(np.interp(h / w, TABLE_R, TABLE_DEG)))
