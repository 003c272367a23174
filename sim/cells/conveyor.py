"""Conveyor workcells: a running belt (a static deck with `surfacevel`) carrying parts past the camera.

conveyor-v0 (S0 conveyor sorting) sorts each picked part into the bin of its class;
bits-v0 (S3) picks six bit types into the nests of a storage box and skips the other six.
The belt runs along world +y at `belt_speed` m/s.
"""

from __future__ import annotations

import mujoco
import numpy as np

from binpick.sim.catalog import part_type
from binpick.sim.cells.base import PlaceTarget, Workcell, add_open_box, env_geom, in_box
from binpick.sim.cells.nests import NestTargets, nest_row
from binpick.sim.errors import ConfigError

BELT_X = 0.45
BELT_Y = (-0.45, 0.60)  # m, belt start and end
BELT_HALF_WIDTH = 0.08
DECK_TOP_Z = 0.04
SORT_BIN_SIZE = (0.11, 0.11)
SORT_BIN_FLOOR_Z = 0.008
SORT_BIN_WALL = 0.05
SORT_BIN_XY = ((0.2, -0.44), (0.2, -0.30), (0.2, 0.30), (0.2, 0.44))
RELEASE_Z = 0.15
BOX_CENTER = np.array([0.22, -0.38])
BOX_FLOOR_Z = 0.015
SLOT_CLEARANCE_M = 0.001
SLOT_AXIAL_CLEARANCE_M = 0.003  # storage-box slots leave slack at the ends
SLOT_WALL_M = 0.004


class _Belt(Workcell):
    floor_z = DECK_TOP_Z
    camera_yaw = np.pi / 2  # image +u along the belt (+y)
    ready_tcp = (BELT_X, 0.12, 0.18)  # above the belt, downstream of the camera's view

    def __init__(self, config) -> None:
        super().__init__(config)
        self.pick_centre = np.array([BELT_X, -0.13])
        self.pick_half = np.array([0.045, 0.09])

    def build_belt(self, spec) -> None:
        body = spec.worldbody.add_body(name="conveyor", pos=[BELT_X, sum(BELT_Y) / 2, 0.0])
        half_len = (BELT_Y[1] - BELT_Y[0]) / 2
        env_geom(body, name="conveyor_frame", type=mujoco.mjtGeom.mjGEOM_BOX,
                 size=[BELT_HALF_WIDTH + 0.01, half_len, (DECK_TOP_Z - 0.004) / 2],
                 pos=[0, 0, (DECK_TOP_Z - 0.004) / 2], rgba=[0.35, 0.36, 0.38, 1])
        deck = env_geom(body, name="belt", type=mujoco.mjtGeom.mjGEOM_BOX, size=[BELT_HALF_WIDTH, half_len, 0.002],
                        pos=[0, 0, DECK_TOP_Z - 0.002], rgba=[0.12, 0.13, 0.14, 1], friction=[0.8, 0.01, 0.0005])
        deck.surfacevel = [0.0, self.config.belt_speed, 0.0, 0.0, 0.0, 0.0]

    def surface_velocity(self) -> np.ndarray:
        return np.array([0.0, self.config.belt_speed, 0.0])

    def in_pick_area(self, point) -> bool:
        return abs(point[0] - BELT_X) < BELT_HALF_WIDTH and BELT_Y[0] < point[1] < BELT_Y[1] and \
            point[2] < DECK_TOP_Z + 0.05


class SortingConveyor(_Belt):
    """Parts on the belt, each sorted into the bin of its class (up to four classes)."""

    floor_geoms = ("table", "belt", *(f"sort_bin{i}_floor" for i in range(len(SORT_BIN_XY))))

    def __init__(self, config) -> None:
        super().__init__(config)
        classes = list(dict.fromkeys(part_type(n).class_name for n in config.part_types))
        if len(classes) > len(SORT_BIN_XY):
            raise ConfigError(f"conveyor sorting has {len(SORT_BIN_XY)} bins, but part_types hold "
                              f"{len(classes)} classes ({', '.join(classes)})")
        self.bins = {c: np.array(xy) for c, xy in zip(classes, SORT_BIN_XY, strict=False)}

    def build(self, spec) -> None:
        self.build_belt(spec)
        colours = ([0.55, 0.33, 0.17, 1], [0.2, 0.45, 0.25, 1], [0.25, 0.3, 0.55, 1], [0.55, 0.5, 0.2, 1])
        for i, xy in enumerate(self.bins.values()):
            add_open_box(spec.worldbody, f"sort_bin{i}", xy, SORT_BIN_SIZE, SORT_BIN_WALL, SORT_BIN_FLOOR_Z,
                         SORT_BIN_FLOOR_Z, colours[i])

    def wants(self, class_name: str) -> bool:
        return class_name in self.bins

    def place_target(self, scene, part, class_name: str) -> PlaceTarget:
        return PlaceTarget(xy=self.bins[class_name].copy(), release_z=RELEASE_Z)

    def judge_place(self, scene, part) -> str | None:
        p = scene.part_point(part)
        for cls, xy in self.bins.items():
            if in_box(p, xy, SORT_BIN_SIZE, SORT_BIN_FLOOR_Z, 0.06):
                return None if cls == part.type.class_name else f"sorted into the {cls} bin"
        return "released part did not land in a sorting bin"


class BitsConveyor(NestTargets, _Belt):
    """Screwdriver bits on the belt: pick types go to their storage-box nest, skip types ride on."""

    floor_geoms = ("table", "belt", "storage_box")

    def __init__(self, config) -> None:
        super().__init__(config)
        picks = [part_type(n) for n in dict.fromkeys(config.part_types) if part_type(n).pick]
        self.nests, row = nest_row(picks, BOX_CENTER, BOX_FLOOR_Z, SLOT_CLEARANCE_M, SLOT_AXIAL_CLEARANCE_M,
                                         spacing=0.016)
        self.box_half = (row / 2 + 0.01, 0.04)

    def build(self, spec) -> None:
        self.build_belt(spec)
        body = spec.worldbody.add_body(name="storage", pos=[*BOX_CENTER, 0.0])
        env_geom(body, name="storage_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[*self.box_half, BOX_FLOOR_Z / 2],
                 pos=[0, 0, BOX_FLOOR_Z / 2], rgba=[0.15, 0.25, 0.45, 1])
        for i, nest in enumerate(self.nests.values()):
            nest.build(spec.worldbody, f"slot{i}", SLOT_WALL_M, [0.12, 0.2, 0.38, 1])
