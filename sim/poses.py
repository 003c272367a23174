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


DOWN = np.array([0.0, 0.0, -1.0])
MAX_TILT_DEG = 30.0  # largest tilt of a finger approach from straight down (the wrist and a bin's walls allow it)


def tool_pose(position: np.ndarray, approach: np.ndarray, jaw: np.ndarray) -> np.ndarray:
    """T_world_tcp with the approach axis (tool z) along `approach` and the jaw axis (tool x) along `jaw` made
    orthogonal to it.  position: (3,) m; approach, jaw: (3,) world directions (any length, not parallel)."""
    z = np.asarray(approach, dtype=float) / np.linalg.norm(approach)
    x = np.asarray(jaw, dtype=float) - (np.asarray(jaw, dtype=float) @ z) * z
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = position
    return T


def tilt_deg(approach) -> float:
    """Angle of an approach direction (3,) from straight down, degrees."""
    a = np.asarray(approach, dtype=float)
    return float(np.degrees(np.arccos(np.clip(a @ DOWN / np.linalg.norm(a), -1.0, 1.0))))


def limit_tilt(approach, max_deg: float) -> np.ndarray:
    """The approach (3,) turned towards straight down until it is at most `max_deg` from it (unit)."""
    a = np.asarray(approach, dtype=float) / np.linalg.norm(approach)
    tilt = tilt_deg(a)
    if tilt <= max_deg:
        return a
    horizontal = a - (a @ DOWN) * DOWN
    horizontal /= np.linalg.norm(horizontal)
    angle = np.radians(max_deg)
    return np.cos(angle) * DOWN + np.sin(angle) * horizontal


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two (3, 3) rotation matrices."""
    cos = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))

