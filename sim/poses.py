"""Pose helpers every layer uses: homogeneous transforms (4, 4), rotations (3, 3), metres and radians."""

from __future__ import annotations

import numpy as np


def tool_down_pose(position: np.ndarray, jaw_yaw: float) -> np.ndarray:
    """T_world_tcp with the approach axis (tool z) pointing down and the jaw axis (tool x)
    at `jaw_yaw` radians about world z.  position: (3,) metres."""
    c, s = np.cos(jaw_yaw), np.sin(jaw_yaw)
    x = np.array([c, s, 0.0])
    z = np.array([0.0, 0.0, -1.0])
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = position
    return T


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two (3, 3) rotation matrices."""
    cos = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))

