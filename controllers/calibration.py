"""Simulated camera and hand-eye calibration with OpenCV on rendered checkerboard views.

Eye-to-hand (the fixed camera): the arm holds a checkerboard beside its gripper in `views`
poses under the camera; `cv2.calibrateCamera` gives the intrinsics and the board poses,
`cv2.calibrateHandEye` (fed the inverted gripper poses, the usual eye-to-hand trick) gives
T_world_camera.  Eye-in-hand (the wrist camera): the board lies in the pick area and the arm
looks at it from `views` poses; hand-eye gives T_gripper_camera.  Only what a real cell
knows is used: the images, the arm's forward kinematics, the board's geometry, and the
camera's nominal mounting (to tell the pattern's two possible corner orders apart).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from binpick.controllers.ik import ArmIK
from binpick.sim.calibration_board import GRIPPER_OFFSET, MIN_VIEWS, corner_points, pattern_size
from binpick.sim.camera import camera_pose_from_mujoco, project
from binpick.sim.errors import ConfigError
from binpick.sim.poses import rotation_angle, tool_down_pose
from binpick.sim.scene import Scene
from binpick.sim.spec_build import WRIST_CAMERA


@dataclass(frozen=True)
class CalibrationResult:
    """K: (3, 3) estimated intrinsics.  dist: (5,) distortion.  T_world_camera: (4, 4) estimate at the
    observation pose (OpenCV convention).  T_gripper_camera: (4, 4) for a wrist camera, else None.
    reprojection_px: RMS reprojection error.  position_error_mm, rotation_error_deg: against the
    true camera pose.  views: boards found and used."""

    K: np.ndarray
    dist: np.ndarray
    T_world_camera: np.ndarray
    T_gripper_camera: np.ndarray | None
    reprojection_px: float
    position_error_mm: float
    rotation_error_deg: float
    views: int

    def to_dict(self) -> dict:
        return {"reprojection_px": self.reprojection_px, "position_error_mm": self.position_error_mm,
                "rotation_error_deg": self.rotation_error_deg, "views": self.views,
                "fx": float(self.K[0, 0]), "fy": float(self.K[1, 1]), "cx": float(self.K[0, 2]),
                "cy": float(self.K[1, 2])}


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T


def _tilted(T: np.ndarray, rx: float, ry: float) -> np.ndarray:
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ Rotation.from_euler("xy", [rx, ry]).as_matrix()
    return out


def _detect(rgb: np.ndarray, expected_uv: np.ndarray) -> np.ndarray | None:
    """Sub-pixel inner corners (N, 2) in the board's corner order, or None if the board is not found."""
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    found, corners = cv2.findChessboardCorners(gray, pattern_size(),
                                               flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not found:
        return None
    corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)).reshape(-1, 2)
    # The pattern reads the same turned by 180 degrees: keep the order nearer the nominal projection.
    if np.linalg.norm(corners[::-1] - expected_uv, axis=1).mean() < np.linalg.norm(corners - expected_uv,
                                                                                    axis=1).mean():
        corners = corners[::-1]
    return corners.astype(np.float32)


def _nominal_camera(scene: Scene) -> np.ndarray:
    """The camera pose by design (no mounting jitter): what the cell's drawings say."""
    if scene.camera == WRIST_CAMERA:
        m, d = scene.model, scene.data
        cam = m.camera(WRIST_CAMERA).id
        return camera_pose_from_mujoco(d.cam_xpos[cam], d.cam_xmat[cam])
    R_mujoco = np.zeros(9)
    mujoco.mju_quat2Mat(R_mujoco, scene.cell.top_camera_quat())
    return camera_pose_from_mujoco(scene.cell.top_camera_position(), R_mujoco)


def _clear_parts(scene: Scene) -> None:
    """Take the parts and occluders out of sight: a cell is calibrated empty."""
    m, d = scene.model, scene.data
    for body in [p.body_id for p in scene.parts if not p.deformable] + scene.clutter_body_ids:
        d.qpos[m.jnt_qposadr[m.body_jntadr[body]] + 2] -= 10.0
    for p in scene.parts:
        for node in p.node_body_ids:  # slide joints x, y, z per node
            d.qpos[m.jnt_qposadr[m.body_jntadr[node]] + 2] -= 10.0
    mujoco.mj_forward(m, d)


def calibrate(scene: Scene, seed: int, views: int = 20, rng_seed: int = 0) -> CalibrationResult:
    """Calibrate the scene camera of the scene of `seed`.  `scene`: a scratch scene of the config, for
    calibration only (it is rebuilt here with a board and left so; never the scene a trial then runs in)."""
    wrist = scene.camera == WRIST_CAMERA
    mount = "table" if wrist else "gripper"
    scene.build(seed, calibration_board=mount)
    m, d = scene.model, scene.data
    _clear_parts(scene)
    ik, rng = ArmIK(robot=scene.config.robot), np.random.default_rng([rng_seed, seed, 3])
    renderer = scene.renderer
    W, H = scene.config.width, scene.config.height
    gripper = m.body("gripper").id
    q_start = scene.start_qpos.copy()
    obj_pts, img_pts, T_world_grippers = _board_views(scene, mount, views, ik, rng)
    if len(img_pts) < MIN_VIEWS:
        raise ConfigError(f"the board was found in {len(img_pts)} views; calibration needs {MIN_VIEWS}")
    flags = cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3
    K0 = np.array([[1.0, 0.0, W / 2], [0.0, 1.0, H / 2], [0.0, 0.0, 1.0]])
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj_pts, img_pts, (W, H), K0, None, flags=flags)
    R_t2c = [cv2.Rodrigues(r)[0] for r in rvecs]
    t_t2c = [t.ravel() for t in tvecs]
    if wrist:
        R_g2b = [T[:3, :3] for T in T_world_grippers]
        t_g2b = [T[:3, 3] for T in T_world_grippers]
    else:  # eye-to-hand: feed the inverted gripper poses; the result is then camera-to-world
        inv = [np.linalg.inv(T) for T in T_world_grippers]
        R_g2b, t_g2b = [T[:3, :3] for T in inv], [T[:3, 3] for T in inv]
    R_c, t_c = cv2.calibrateHandEye(R_g2b, t_g2b, R_t2c, t_t2c, method=cv2.CALIB_HAND_EYE_PARK)
    T_hand_eye = _pose(R_c, t_c)
    d.qpos[scene.arm_qadr] = q_start
    mujoco.mj_forward(m, d)
    T_true = renderer.camera_pose(scene.camera)
    if wrist:
        T_gripper_camera = T_hand_eye
        T_est = _pose(d.xmat[gripper].reshape(3, 3), d.xpos[gripper]) @ T_gripper_camera
    else:
        T_gripper_camera, T_est = None, T_hand_eye
    return CalibrationResult(
        K=K, dist=dist.ravel(), T_world_camera=T_est, T_gripper_camera=T_gripper_camera, reprojection_px=float(rms),
        position_error_mm=float(1000 * np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])),
        rotation_error_deg=float(np.degrees(rotation_angle(T_est[:3, :3], T_true[:3, :3]))), views=len(img_pts))


def _board_views(scene: Scene, mount: str, views: int, ik: ArmIK, rng: np.random.Generator) -> tuple[list, list, list]:
    """Up to `views` arm poses where the camera finds the whole board (3 tries a view): the board's corners
    (board frame, z = 0), where the camera found them (px), and the gripper pose (world) of each view."""
    m, d, renderer = scene.model, scene.data, scene.renderer
    wrist = mount == "table"
    board = m.body("calibration_board").id
    gripper = m.body("gripper").id
    corners_board = corner_points(mount)
    obj = (corners_board - [0.0, 0.0, corners_board[0, 2]]).astype(np.float32)  # z = 0: a planar target
    centre = np.array([*scene.cell.pick_centre, scene.cell.floor_z])
    q_start = scene.start_qpos.copy()
    T_start = ik.fk(q_start)
    obj_pts, img_pts, T_world_grippers = [], [], []
    for _ in range(views * 3):
        if len(img_pts) >= views:
            break
        if wrist:  # look at the board on the table from around the observation pose
            p = T_start[:3, 3] + [*rng.uniform(-0.08, 0.08, 2), rng.uniform(-0.22, 0.0)]
            T = _tilted(tool_down_pose(p, rng.uniform(-0.6, 0.6)), *rng.uniform(-0.35, 0.35, 2))
        else:  # hold the board under the fixed camera, the arm on the far side of the gripper from it
            yaw = float(np.arctan2(centre[1], centre[0])) + rng.uniform(-0.3, 0.3)
            reach = np.array([np.cos(yaw), np.sin(yaw)]) * GRIPPER_OFFSET[0]
            p = np.array([*(centre[:2] - reach + rng.uniform(-0.04, 0.04, 2)), centre[2] + rng.uniform(0.08, 0.2)])
            T = _tilted(tool_down_pose(p, yaw), *rng.uniform(-0.45, 0.45, 2))
        res = ik.solve(T, q_start)
        if not res.converged:
            continue
        d.qpos[scene.arm_qadr] = res.q
        mujoco.mj_forward(m, d)
        T_world_board = _pose(d.xmat[board].reshape(3, 3), d.xpos[board])
        K_nominal = renderer.intrinsics(scene.camera)
        T_nominal = _nominal_camera(scene)
        expected, _ = project((T_world_board[:3, :3] @ corners_board.T).T + T_world_board[:3, 3], K_nominal,
                              T_nominal)
        corners = _detect(renderer.rgb(scene.camera), expected)
        if corners is None:
            continue
        obj_pts.append(obj)
        img_pts.append(corners)
        T_world_grippers.append(_pose(d.xmat[gripper].reshape(3, 3), d.xpos[gripper]))
    return obj_pts, img_pts, T_world_grippers
