"""Nests: pockets shaped like a part's resting footprint, with a clearance and finger reliefs.

A nest frame is the part's resting orientation turned by the nest yaw about the vertical,
centred on the footprint; the pocket is symmetric about the grasp point, since a part may
arrive turned by 180 degrees.  The walls the jaw crosses are cut where the fingers go down
beside the part (the reliefs of a real fixture), so a part can be set into a pocket only
a fraction of a millimetre wider than itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from binpick.sim.cells.base import PlaceTarget, env_geom
from binpick.sim.errors import ConfigError
from binpick.sim.parts import PartType
from binpick.sim.robot import PAD_SIZE_M

WALL_M = 0.004  # wall thickness
RELIEF_M = PAD_SIZE_M[1] + 0.008  # wall cut-out width for a finger (pad width + slack), m
RELEASE_GAP_M = 0.0015  # part bottom above the nest floor when the gripper opens, m
TIP_CLEARANCE_M = 0.0004  # fingertip above the part's bottom when it was picked (detector.lifting)


def _yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Nest:
    """One pocket.  centre: (2,) world xy of the footprint centre.  yaw: long-axis yaw, rad.
    floor_z: pocket floor height, m.  clearance: gap to the part on each side, m.
    axial_clearance: gap at each end of the long axis, m."""

    part_type: PartType
    centre: np.ndarray
    yaw: float
    floor_z: float
    clearance: float
    axial_clearance: float

    def _rest_frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        lo, hi = self.part_type.rest_extents()
        mid = (lo + hi) / 2
        R_rest = _rotation(self.part_type.rest_quat)
        g = R_rest @ np.asarray(self.part_type.grasp_point) - mid  # grasp point, rest frame about the centre
        return lo - mid, hi - mid, np.array([g[0], g[1], g[2] - (lo[2] - mid[2])])

    def build(self, parent: mujoco.MjsBody, name: str, wall_height: float, rgba) -> None:
        lo, hi, g = self._rest_frame()
        c, ca = self.clearance, self.axial_clearance
        # Symmetric about the grasp point: the part may arrive turned by 180 degrees (the jaw is symmetric).
        hx, hy = max(g[0] - lo[0], hi[0] - g[0]), max(g[1] - lo[1], hi[1] - g[1])
        x0, x1, y0, y1 = g[0] - hx - ca, g[0] + hx + ca, g[1] - hy - c, g[1] + hy + c
        body = parent.add_body(name=name, pos=[*self.centre, self.floor_z],
                               quat=[np.cos(self.yaw / 2), 0, 0, np.sin(self.yaw / 2)])
        hz = wall_height / 2
        jaw_across = self.part_type.jaw != "along"
        # walls along x at y0 and y1 (cut at the grasp if the jaw runs along y), walls along y at x0 and x1
        for k, y in enumerate((y0 - WALL_M / 2, y1 + WALL_M / 2)):
            spans = [(x0 - WALL_M, x1 + WALL_M)]
            if jaw_across:
                spans = [(x0 - WALL_M, g[0] - RELIEF_M / 2), (g[0] + RELIEF_M / 2, x1 + WALL_M)]
            for j, (a, b) in enumerate(spans):
                if b - a > 0.001:
                    env_geom(body, name=f"{name}_wx{k}{j}", type=mujoco.mjtGeom.mjGEOM_BOX,
                             size=[(b - a) / 2, WALL_M / 2, hz], pos=[(a + b) / 2, y, hz], rgba=rgba)
        for k, x in enumerate((x0 - WALL_M / 2, x1 + WALL_M / 2)):
            spans = [(y0, y1)] if jaw_across else [(y0, g[1] - RELIEF_M / 2), (g[1] + RELIEF_M / 2, y1)]
            if jaw_across and (g[0] - RELIEF_M / 2 < x0 if k == 0 else g[0] + RELIEF_M / 2 > x1):
                inner = max(self.part_type.grasp_width / 2 - 0.0005, 0.0005)  # a finger passes this end
                spans = [(-inner, inner)]
            for j, (a, b) in enumerate(spans):
                if b - a > 0.001:
                    env_geom(body, name=f"{name}_wy{k}{j}", type=mujoco.mjtGeom.mjGEOM_BOX,
                             size=[WALL_M / 2, (b - a) / 2, hz], pos=[x, (a + b) / 2, hz], rgba=rgba)

    def grasp_point_target(self) -> np.ndarray:
        """(3,) world grasp point of the part seated in the nest."""
        _, _, g = self._rest_frame()
        xy = self.centre + _yaw_matrix(self.yaw) @ g[:2]
        return np.array([xy[0], xy[1], self.floor_z + g[2]])

    def jaw_yaw(self) -> float:
        return self.yaw + (np.pi / 2 if self.part_type.jaw != "along" else 0.0)

    def place_target(self) -> PlaceTarget:
        return PlaceTarget(xy=self.grasp_point_target()[:2], release_z=self.floor_z + RELEASE_GAP_M + TIP_CLEARANCE_M,
                           yaw=self.jaw_yaw())

    def judge(self, grasp_point_world: np.ndarray, long_axis_world: np.ndarray) -> str | None:
        """None if the part is seated: grasp point within the clearances (+0.6 mm) of the target, down on
        the floor (within 1 mm), long axis within 4 degrees of the nest's."""
        target = self.grasp_point_target()
        along = np.array([np.cos(self.yaw), np.sin(self.yaw)])
        delta = grasp_point_world[:2] - target[:2]
        err_xy = float(np.linalg.norm(delta))
        err_axial, err_lateral = abs(float(delta @ along)), abs(float(delta @ [-along[1], along[0]]))
        err_z = float(grasp_point_world[2] - target[2])
        axis = long_axis_world[:2] / max(np.linalg.norm(long_axis_world[:2]), 1e-9)
        yaw_err = np.degrees(np.arccos(min(1.0, abs(axis @ [np.cos(self.yaw), np.sin(self.yaw)]))))
        if (err_lateral > self.clearance + 0.0006 or err_axial > self.axial_clearance + 0.0006
                or abs(err_z) > 0.001 or yaw_err > 4.0):
            return (f"part not seated in its nest (offset {1000 * err_xy:.1f} mm, height {1000 * err_z:+.1f} mm, "
                    f"yaw {yaw_err:.1f} deg)")
        return None


def _rotation(q) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, dtype=float))
    return R.reshape(3, 3)


def nest_row(types: list[PartType], centre, floor_z: float, clearance: float, axial_clearance: float,
             spacing: float = 0.02) -> tuple[dict[str, Nest], float]:
    """One nest per type side by side along world x, centred on `centre` (world xy); each nest's long
    axis runs along world y.  Returns the nests by class name and the row length, m (one type per class)."""
    classes = [pt.class_name for pt in types]
    if len(set(classes)) != len(classes):
        raise ConfigError(f"nests are chosen by detected class: give one part type per class, got {classes}")
    widths = []
    for pt in types:
        lo, hi = pt.rest_extents()
        widths.append(hi[1] - lo[1] + 2 * clearance + 2 * WALL_M)
    length = sum(widths) + spacing * (len(types) - 1)
    nests, x = {}, float(centre[0]) - length / 2
    for pt, width in zip(types, widths, strict=False):
        nests[pt.class_name] = Nest(pt, np.array([x + width / 2, float(centre[1])]), np.pi / 2, floor_z, clearance,
                                     axial_clearance)
        x += width + spacing
    return nests, length


class NestTargets:
    """Workcell behaviour for a task that sets each part into the nest of its (detected) class; the
    workcell fills `self.nests` (class name -> Nest)."""

    nests: dict[str, Nest]

    def wants(self, class_name: str) -> bool:
        return class_name in self.nests

    def place_target(self, scene, part, class_name: str) -> PlaceTarget:
        if class_name not in self.nests:
            raise ConfigError(f"no nest for class {class_name!r}; nests: {', '.join(self.nests)}")
        return self.nests[class_name].place_target()

    def judge_place(self, scene, part) -> str | None:
        if part.type.class_name not in self.nests:
            return f"picked a {part.type.class_name}, which has no nest here"
        T = scene.part_pose(part)
        return self.nests[part.type.class_name].judge(scene.part_point(part), T[:3, :3] @ part.type.long_axis)
