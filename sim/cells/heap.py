"""heap-v0's workcell: a deep small-load carrier heaped with poured parts, picked into a drop bin beside it.

The carrier is an injection-moulded box of the VDA small-load-carrier kind: 400 x 300 mm inside at the
rim, 150 mm deep, walls 4 mm thick and drafted 2 degrees (the box is narrower at its floor, as moulded
boxes are so that they stack and release from the mould).  Parts are poured in from a hopper above its
centre (sim/layout.py's pour layout) and settle into a heap; the camera looks down from 0.9 m above the
floor.  MuJoCo's island sleeping is on in this cell only: a settled heap costs next to nothing to step,
and the gripper wakes just the parts it disturbs (docs/DESIGN.md, "Heaps").
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from binpick.sim.catalog import part_type
from binpick.sim.cells.base import DropBox, DropBoxTarget, Workcell, add_open_box, env_geom
from binpick.sim.cells.tray import BIN_CENTER, BIN_FLOOR_Z, BIN_SIZE, BIN_WALL_HEIGHT, RELEASE_Z

KLT_CENTER = np.array([0.46, 0.0])
KLT_RIM_INNER = (0.40, 0.30)  # m, inner x, y at the rim
KLT_DEPTH = 0.15  # m, floor top to rim
KLT_WALL = 0.004  # m
KLT_DRAFT_DEG = 2.0
KLT_FLOOR_Z = 0.008  # m, floor top (the floor plate and its feet below)
KLT_RIM_Z = KLT_FLOOR_Z + KLT_DEPTH
HOPPER_HALF = (0.09, 0.07)  # m, half-size of the pour column above the carrier's centre
POUR_BOTTOM_M = 0.03  # m above the floor: the lowest layer of the pour
POUR_TOP_M = 0.40  # m above the floor: the highest (the column's height sets how many parts fit)
POUR_GAP = 0.003  # m between the bounding spheres of neighbours in the pour column
RIM_CLEARANCE_M = 0.04  # the tool tip starts its approach, and ends its lift, this far above the rim


def klt_floor_inner() -> tuple[float, float]:
    """(x, y) inner size at the floor, m: the rim's less the draft on both sides."""
    shrink = 2 * KLT_DEPTH * math.tan(math.radians(KLT_DRAFT_DEG))
    return KLT_RIM_INNER[0] - shrink, KLT_RIM_INNER[1] - shrink


def add_drafted_box(parent: mujoco.MjsBody, name: str, centre, rgba) -> None:
    """The carrier: a floor plate and four walls leaning out by the draft angle (inner faces from the floor's
    inner edge up to the rim's)."""
    body = parent.add_body(name=name, pos=[centre[0], centre[1], 0.0])
    fx, fy = (s / 2 for s in klt_floor_inner())
    rx, ry = KLT_RIM_INNER[0] / 2, KLT_RIM_INNER[1] / 2
    env_geom(body, name=f"{name}_floor", type=mujoco.mjtGeom.mjGEOM_BOX,
             size=[fx + KLT_WALL, fy + KLT_WALL, KLT_FLOOR_Z / 2], pos=[0, 0, KLT_FLOOR_Z / 2], rgba=rgba)
    draft = math.radians(KLT_DRAFT_DEG)
    slant_half = KLT_DEPTH / math.cos(draft) / 2
    darker = [c * 0.85 for c in rgba[:3]] + [rgba[3]]
    zc = KLT_FLOOR_Z + KLT_DEPTH / 2
    for side, (axis, sign) in {"px": (0, 1), "nx": (0, -1), "py": (1, 1), "ny": (1, -1)}.items():
        floor_edge, rim_edge = (fx, rx) if axis == 0 else (fy, ry)
        mid = (floor_edge + rim_edge) / 2 + KLT_WALL / 2 * math.cos(draft)  # centre of the wall's thickness
        # along the wall: the other axis' rim half-size plus the walls at the corners
        along = (ry if axis == 0 else rx) + KLT_WALL
        pos = [0.0, 0.0, zc - KLT_WALL / 2 * math.sin(draft)]
        pos[axis] = sign * mid
        # tilt the wall's long (z) axis outward by the draft: about +y for the x walls, about -x for the y walls
        angle = sign * draft
        quat = [math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0] if axis == 0 else \
            [math.cos(angle / 2), -math.sin(angle / 2), 0.0, 0.0]
        size = [KLT_WALL / 2, along, slant_half] if axis == 0 else [along, KLT_WALL / 2, slant_half]
        env_geom(body, name=f"{name}_wall_{side}", type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos, quat=quat,
                 rgba=darker)


class HeapCell(DropBoxTarget, Workcell):
    """A heap of poured parts in a deep carrier, picked into the drop bin of the tray cell."""

    drop_box = DropBox(BIN_CENTER, BIN_SIZE, BIN_FLOOR_Z, 0.06, RELEASE_Z, "drop bin")

    floor_z = KLT_FLOOR_Z
    floor_geoms = ("table", "klt_floor", "drop_bin_floor")
    pours = True
    # 2 mm, not the 0.5 mm of the other cells: with 0.5 mm a screw on its side can roll in circles on the heap
    # for seconds, keeping its whole island of parts awake (docs/DESIGN.md, "Heaps")
    rolling_friction = 0.002
    approach_clearance_z = KLT_RIM_Z + RIM_CLEARANCE_M
    transport_height = KLT_RIM_Z + 0.10  # fingertips: a hanging part clears the rim on its way out

    def __init__(self, config) -> None:
        super().__init__(config)
        self.pick_centre = KLT_CENTER.copy()
        self.pick_half = np.array(klt_floor_inner()) / 2

    def build(self, spec) -> None:
        spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
        add_drafted_box(spec.worldbody, "klt", self.pick_centre, [0.18, 0.32, 0.62, 1])
        add_open_box(spec.worldbody, "drop_bin", BIN_CENTER, BIN_SIZE, BIN_WALL_HEIGHT, BIN_FLOOR_Z, BIN_FLOOR_Z,
                     [0.55, 0.33, 0.17, 1])

    def in_pick_area(self, point) -> bool:
        c, (hx, hy) = self.pick_centre, KLT_RIM_INNER
        return abs(point[0] - c[0]) < hx / 2 and abs(point[1] - c[1]) < hy / 2 and point[2] < KLT_RIM_Z

    def hopper(self) -> tuple[np.ndarray, np.ndarray]:
        """(centre, half-size) of the pour column over the carrier, world xy m."""
        return self.pick_centre.copy(), np.array(HOPPER_HALF)

    def pour_capacity(self, part_types) -> int:
        """How many parts of `part_types` (catalog names) the pour column holds: as many as a cubic lattice over
        the hopper from POUR_BOTTOM_M to POUR_TOP_M has cells, its pitch the bounding sphere of the largest type
        and POUR_GAP (the pour itself is random, sim/layout.py; a full column tops out somewhat higher)."""
        pitch = 2 * max(part_type(n).bounding_radius for n in part_types) + POUR_GAP
        across = np.maximum(np.floor(2 * np.array(HOPPER_HALF) / pitch), 1)
        return int(np.prod(across) * (np.floor((POUR_TOP_M - POUR_BOTTOM_M) / pitch) + 1))
