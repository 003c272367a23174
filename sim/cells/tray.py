"""bin-v0's workcell: a shallow tray of parts and a drop bin beside it."""

from __future__ import annotations

import numpy as np

from binpick.sim.cells.base import DropBox, DropBoxTarget, Workcell, add_open_box

TRAY_WALL_HEIGHT = 0.04  # m above the floor
BIN_CENTER = np.array([0.15, -0.42])
BIN_SIZE = (0.16, 0.14)  # m, inner x, y
BIN_FLOOR_Z = 0.008
BIN_WALL_HEIGHT = 0.05
RELEASE_Z = 0.10  # m, fingertip height over the drop bin when the gripper opens (lower: fewer bounce out)


class TrayCell(DropBoxTarget, Workcell):
    """Parts in a tray (inner size from the config), picked into a drop bin."""

    drop_box = DropBox(BIN_CENTER, BIN_SIZE, BIN_FLOOR_Z, 0.06, RELEASE_Z, "drop bin")

    floor_z = 0.01
    floor_geoms = ("table", "tray_floor", "drop_bin_floor")

    def __init__(self, config) -> None:
        super().__init__(config)
        self.pick_centre = np.array([0.45, 0.0])
        self.pick_half = np.array(config.tray_size) / 2

    def build_tray(self, spec) -> None:
        add_open_box(spec.worldbody, "tray", self.pick_centre, self.config.tray_size, TRAY_WALL_HEIGHT, self.floor_z,
                     self.floor_z, [0.28, 0.36, 0.46, 1])

    def build(self, spec) -> None:
        self.build_tray(spec)
        add_open_box(spec.worldbody, "drop_bin", BIN_CENTER, BIN_SIZE, BIN_WALL_HEIGHT, BIN_FLOOR_Z, BIN_FLOOR_Z,
                     [0.55, 0.33, 0.17, 1])
