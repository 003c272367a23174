"""bags-v0's workcell (S2): a washing-machine-like drum with a narrow top opening holding soft wash
bags, and a basket the suction tool puts each bag into.

The drum is a floor disc, 24 wall staves and a lid ring; the opening is the only way in.
"""

from __future__ import annotations

import mujoco
import numpy as np

from binpick.sim.cells.base import DropBox, DropBoxTarget, Workcell, add_open_box, env_geom

DRUM_CENTER = np.array([0.50, 0.0])
DRUM_RADIUS = 0.28  # m, inner
DRUM_FLOOR_Z = 0.02
DRUM_TOP_Z = 0.22
OPENING_RADIUS = 0.16  # m, the lid's opening
STAVES = 24
BASKET_CENTER = np.array([0.12, -0.46])
BASKET_SIZE = (0.26, 0.20)
BASKET_FLOOR_Z = 0.008
BASKET_WALL = 0.08
EXIT_RADIUS = 0.07  # m: a bag hanging from the needle this far off the axis passes the opening
RELEASE_Z = 0.34  # m, needle tip height over the basket when the suction lets go


class DrumCell(DropBoxTarget, Workcell):
    """Bags piled in a drum; picked through the opening, one by one, into a basket."""

    drop_box = DropBox(BASKET_CENTER, BASKET_SIZE, BASKET_FLOOR_Z, 0.2, RELEASE_Z, "basket")

    floor_z = DRUM_FLOOR_Z
    floor_geoms = ("table",)
    transport_height = 0.42  # m, needle tip: a hanging bag clears the drum and the basket

    def __init__(self, config) -> None:
        super().__init__(config)
        self.pick_centre = DRUM_CENTER.copy()
        self.pick_half = np.array([DRUM_RADIUS, DRUM_RADIUS])  # bags are kept inside the round wall by holds()

    def build(self, spec) -> None:
        body = spec.worldbody.add_body(name="drum", pos=[*DRUM_CENTER, 0.0])
        grey = [0.7, 0.72, 0.75, 1]
        env_geom(body, name="drum_floor", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[DRUM_RADIUS + 0.01, 0.01, 0],
                 pos=[0, 0, DRUM_FLOOR_Z - 0.01], rgba=[0.55, 0.57, 0.6, 1])
        wall, half_h = 0.01, (DRUM_TOP_Z - DRUM_FLOOR_Z) / 2
        chord = (DRUM_RADIUS + wall) * np.tan(np.pi / STAVES)
        for i in range(STAVES):
            a = 2 * np.pi * i / STAVES
            r = DRUM_RADIUS + wall / 2
            env_geom(body, name=f"drum_stave{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[wall / 2, chord, half_h],
                     pos=[r * np.cos(a), r * np.sin(a), DRUM_FLOOR_Z + half_h],
                     quat=[np.cos(a / 2), 0, 0, np.sin(a / 2)], rgba=grey)
        ring_w = DRUM_RADIUS + wall - OPENING_RADIUS
        lid_chord = (DRUM_RADIUS + wall) * np.tan(np.pi / STAVES)
        for i in range(STAVES):
            a = 2 * np.pi * (i + 0.5) / STAVES
            r = OPENING_RADIUS + ring_w / 2
            env_geom(body, name=f"drum_lid{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[ring_w / 2, lid_chord, 0.006],
                     pos=[r * np.cos(a), r * np.sin(a), DRUM_TOP_Z - 0.006],
                     quat=[np.cos(a / 2), 0, 0, np.sin(a / 2)], rgba=[0.82, 0.84, 0.86, 1])
        add_open_box(spec.worldbody, "basket", BASKET_CENTER, BASKET_SIZE, BASKET_WALL, BASKET_FLOOR_Z,
                     BASKET_FLOOR_Z, [0.3, 0.45, 0.6, 1])

    approach_clearance_z = DRUM_TOP_Z + 0.06
    max_pile_height = 0.14  # bags stay below the lid
    max_tool_tilt_deg = 15.0  # the needle's shaft must clear the lid's edge
    ready_tcp = (0.40, -0.20, 0.50)  # the needle waits above the drum's rim

    def holds(self, xy, radius: float) -> bool:
        return bool(np.hypot(*(np.asarray(xy) - DRUM_CENTER)) + radius < DRUM_RADIUS - 0.01)

    def reachable(self, point) -> bool:
        return bool(np.hypot(*(np.asarray(point[:2]) - DRUM_CENTER)) < OPENING_RADIUS - 0.06)

    def extraction(self, tip_world: np.ndarray) -> list[np.ndarray]:
        """Up clear of the neighbours, in towards the drum's axis only as far as the opening needs (a
        hanging bag dragged sideways through the pile catches), then up through the opening."""
        z = float(tip_world[2])
        low = max(z, min(z + 0.05, DRUM_TOP_Z - 0.06))  # the held bag's top stays under the lid
        offset = np.asarray(tip_world[:2]) - DRUM_CENTER
        radius = float(np.linalg.norm(offset))
        inner = offset * min(1.0, EXIT_RADIUS / radius) if radius > 1e-9 else offset
        return [np.array([*tip_world[:2], low]), np.array([*(DRUM_CENTER + inner), low]),
                np.array([*(DRUM_CENTER + inner), DRUM_TOP_Z + 0.16])]

    def extracted(self, scene, part) -> bool:
        """Out of the drum: the bag's lowest point has cleared the lid."""
        return bool(scene.flex_vertices(part)[:, 2].min() > DRUM_TOP_Z + 0.01)

    def in_pick_area(self, point) -> bool:
        return bool(np.hypot(*(np.asarray(point[:2]) - DRUM_CENTER)) < DRUM_RADIUS and point[2] < DRUM_TOP_Z)
