"""A checkerboard calibration target (drawn only: it never collides).

The board has BOARD_SQUARES squares of SQUARE_M[mount] with a white margin; its inner corners, in
the board body's frame, are `corner_points(mount)` (z up out of the printed face)."""

from __future__ import annotations

import mujoco
import numpy as np

from binpick.sim.errors import ConfigError

MIN_VIEWS = 6  # board views a calibration needs
MAX_VIEWS = 200  # --views: more adds nothing to a checkerboard calibration but minutes

BOARD_BODY = "calibration_board"
BOARD_SQUARES = (9, 6)
SQUARE_M = {"gripper": 0.015, "table": 0.025}  # m: the table board fills more of a wide wrist view
MARGIN_M = 0.012
THICKNESS_M = 0.002
GRIPPER_OFFSET = (0.15, 0.0, 0.03)  # m in the gripper frame: beyond the jaw, printed face away from the tool


def corner_points(mount: str) -> np.ndarray:
    """(N, 3) inner corners in the board frame, row by row along x (OpenCV's pattern order)."""
    nx, ny = BOARD_SQUARES
    xs = (np.arange(1, nx) - nx / 2) * SQUARE_M[mount]
    ys = (np.arange(1, ny) - ny / 2) * SQUARE_M[mount]
    return np.array([[x, y, THICKNESS_M / 2] for y in ys for x in xs])


def pattern_size() -> tuple[int, int]:
    """Inner corners per row and per column, as cv2.findChessboardCorners wants them."""
    return BOARD_SQUARES[0] - 1, BOARD_SQUARES[1] - 1


def add_board(spec: mujoco.MjSpec, mount: str, table_point: np.ndarray) -> None:
    """Add the board held by the gripper (mount "gripper") or lying at `table_point` (mount "table")."""
    if mount not in ("gripper", "table"):
        raise ConfigError(f"calibration board mount must be 'gripper' or 'table', got {mount!r}")
    if spec.texture("checker") is None:
        spec.add_texture(name="checker", type=mujoco.mjtTexture.mjTEXTURE_2D,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=512, height=512, rgb1=[1, 1, 1],
                         rgb2=[0, 0, 0])
        mat = spec.add_material(name="checker_board", texrepeat=[BOARD_SQUARES[0] / 2, BOARD_SQUARES[1] / 2])
        textures = list(mat.textures)
        textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = "checker"
        mat.textures = textures
    if mount == "gripper":  # face along -z of the gripper: up when the tool points down
        body = spec.body("gripper").add_body(name=BOARD_BODY, pos=list(GRIPPER_OFFSET), quat=[0, 1, 0, 0])
    else:
        body = spec.worldbody.add_body(name=BOARD_BODY, pos=[table_point[0], table_point[1], table_point[2] + 0.001])
    half = np.array(BOARD_SQUARES) * SQUARE_M[mount] / 2
    body.add_geom(name="board_face", type=mujoco.mjtGeom.mjGEOM_BOX, size=[*half, THICKNESS_M / 2],
                  material="checker_board", contype=0, conaffinity=0, group=2, density=0.0)
    body.add_geom(name="board_margin", type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[*(half + MARGIN_M), THICKNESS_M / 2 * 0.9], pos=[0, 0, -0.0002], rgba=[1, 1, 1, 1],
                  contype=0, conaffinity=0, group=2, density=0.0)
