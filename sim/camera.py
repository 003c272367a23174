"""Pinhole camera maths and the Frame a camera observes.

Camera frame convention (OpenCV): x right, y down, z forward along the optical axis.
MuJoCo cameras look along their -z with +y up; `T_world_camera` here is already
converted to the OpenCV convention.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


def intrinsics_from_fovy(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """K (3, 3) for square pixels: fy = (H/2)/tan(fovy/2), fx = fy, centre at the image centre."""
    fy = (height / 2.0) / np.tan(np.deg2rad(fovy_deg) / 2.0)
    return np.array([[fy, 0.0, width / 2.0], [0.0, fy, height / 2.0], [0.0, 0.0, 1.0]])


def camera_pose_from_mujoco(cam_xpos: np.ndarray, cam_xmat: np.ndarray) -> np.ndarray:
    """T_world_camera (4, 4), OpenCV convention, from MuJoCo's camera position and (9,) matrix."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(cam_xmat).reshape(3, 3) @ _MUJOCO_TO_OPENCV
    T[:3, 3] = cam_xpos
    return T


def project(points_world: np.ndarray, K: np.ndarray, T_world_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project (N, 3) world points to pixels.  Returns uv (N, 2) and depth z (N,) in metres."""
    pts = np.atleast_2d(points_world)
    R, t = T_world_camera[:3, :3], T_world_camera[:3, 3]
    p_cam = (pts - t) @ R
    z = p_cam[:, 2]
    uv = (p_cam[:, :2] / z[:, None]) * np.array([K[0, 0], K[1, 1]]) + K[:2, 2]
    return uv, z


def backproject(uv: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
    """Lift pixels (N, 2) with planar depths (N,) in metres to world points (N, 3).  (Column by column: numpy's
    broadcasting over rows of 2 or 3 costs several times the arithmetic.)"""
    uv = np.atleast_2d(uv).astype(float, copy=False)
    z = np.atleast_1d(depth).astype(float)
    p_cam = np.empty((z.size, 3))
    np.multiply((uv[:, 0] - K[0, 2]) / K[0, 0], z, out=p_cam[:, 0])
    np.multiply((uv[:, 1] - K[1, 2]) / K[1, 1], z, out=p_cam[:, 1])
    p_cam[:, 2] = z
    p_world = p_cam @ T_world_camera[:3, :3].T
    p_world += T_world_camera[:3, 3]
    return p_world


def horizontal_axis(uv, angle: float, depth: float, K: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
    """Unit horizontal world direction (3,) of the image direction `angle` (rad, from +u towards
    +v) at pixel uv, both points taken at planar `depth` (m)."""
    return horizontal_axes(uv, np.array([angle]), depth, K, T_world_camera)[0]


def horizontal_axes(uv, angles: np.ndarray, depth: float, K: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
    """horizontal_axis for (A,) angles at one pixel: (A, 3) unit horizontal world directions."""
    c = np.asarray(uv, dtype=float)
    angles = np.asarray(angles, dtype=float)
    ends = c + 10.0 * np.column_stack([np.cos(angles), np.sin(angles)])
    p = backproject(np.vstack([c[None], ends]), np.full(len(angles) + 1, depth), K, T_world_camera)
    d = p[1:] - p[0]
    d[:, 2] = 0.0
    return d / np.sqrt((d * d).sum(axis=1, keepdims=True))


@dataclass(frozen=True)
class Frame:
    """One observation of one camera.

    rgb: (H, W, 3) uint8.  depth: (H, W) float32 planar depth in metres.
    seg: (H, W) int32 part instance index, -1 where no part is seen.
    K: (3, 3) intrinsics.  T_world_camera: (4, 4), OpenCV convention.  time: sim seconds.
    labels: ground truth of the parts, where the frame comes with it (a frame read from a
    dataset); only the oracle reads it.
    """

    rgb: np.ndarray
    depth: np.ndarray
    seg: np.ndarray
    K: np.ndarray
    T_world_camera: np.ndarray
    time: float
    labels: tuple | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth.shape
