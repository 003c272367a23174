"""fixture-v0's workcell: pins and terminals in a tray, set into the nests of a fixture plate."""

from __future__ import annotations

import mujoco
import numpy as np

from binpick.sim.catalog import part_type
from binpick.sim.cells.base import env_geom
from binpick.sim.cells.nests import NestTargets, nest_row
from binpick.sim.cells.tray import TrayCell

PLATE_CENTER = np.array([0.2, -0.40])
PLATE_TOP_Z = 0.02
NEST_CLEARANCE_M = 0.0005
NEST_WALL_M = 0.003


class FixtureCell(NestTargets, TrayCell):
    """Parts in a tray; each picked part goes into the nest of its type (0.5 mm clearance)."""

    floor_geoms = ("table", "tray_floor", "fixture_plate")

    def __init__(self, config) -> None:
        super().__init__(config)
        types = [part_type(n) for n in dict.fromkeys(config.part_types)]
        self.nests, row_len = nest_row(types, PLATE_CENTER, PLATE_TOP_Z, NEST_CLEARANCE_M, NEST_CLEARANCE_M)
        self.plate_half = (row_len / 2 + 0.01, 0.035)

    def build(self, spec) -> None:
        self.build_tray(spec)
        plate = spec.worldbody.add_body(name="fixture", pos=[*PLATE_CENTER, 0.0])
        env_geom(plate, name="fixture_plate", type=mujoco.mjtGeom.mjGEOM_BOX,
                 size=[*self.plate_half, PLATE_TOP_Z / 2], pos=[0, 0, PLATE_TOP_Z / 2], rgba=[0.55, 0.57, 0.6, 1])
        for i, nest in enumerate(self.nests.values()):
            nest.build(spec.worldbody, f"nest{i}", NEST_WALL_M, [0.35, 0.37, 0.42, 1])
