"""household-v0's workcell (S1): household objects in clutter on a table, picked into a box."""

from __future__ import annotations

import numpy as np

from binpick.sim.cells.base import DropBox, DropBoxTarget, Workcell, add_open_box

BOX_CENTER = np.array([0.12, -0.45])
BOX_SIZE = (0.24, 0.20)
BOX_FLOOR_Z = 0.008
BOX_WALL = 0.06
RELEASE_Z = 0.30  # m: the tallest object (a 115 mm can held at its top) clears the walls


class HouseholdTable(DropBoxTarget, Workcell):
    """Objects lying or standing on a table mat; the wrist camera looks from an observation pose."""

    drop_box = DropBox(BOX_CENTER, BOX_SIZE, BOX_FLOOR_Z, 0.2, RELEASE_Z, "box")

    floor_z = 0.005
    floor_geoms = ("table", "mat_floor", "box_floor")

    def __init__(self, config) -> None:
        super().__init__(config)
        self.pick_centre = np.array([0.48, 0.0])
        self.pick_half = np.array(config.tray_size) / 2

    def build(self, spec) -> None:
        add_open_box(spec.worldbody, "mat", self.pick_centre, self.config.tray_size, 0.004, self.floor_z,
                     self.floor_z, [0.55, 0.58, 0.52, 1], wall=0.004)
        add_open_box(spec.worldbody, "box", BOX_CENTER, BOX_SIZE, BOX_WALL, BOX_FLOOR_Z, BOX_FLOOR_Z,
                     [0.62, 0.48, 0.3, 1])
