"""What every workcell provides: its geometry, where parts appear, where a picked part goes, and the judge.

World frame: z up, the table top at z = 0, the robot base at the origin.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import mujoco
import numpy as np

ENV_CONTYPE, ENV_CONAFFINITY = 1, 3  # robot geoms are contype 2 / conaffinity 1: no self-collision
TOP_CAMERA = "top"


@dataclass(frozen=True)
class PlaceTarget:
    """Where a held part goes.

    xy: (2,) world position of the part's grasp point at release, m.  release_z: fingertip height at
    release, m (the executor descends to it from the transport height).  yaw: jaw yaw at release, rad
    (None: keep the yaw the part was picked with).
    """

    xy: np.ndarray
    release_z: float
    yaw: float | None = None


def env_geom(body: mujoco.MjsBody, **kw) -> mujoco.MjsGeom:
    """A static environment geom (collides with parts and robot)."""
    g = body.add_geom(**kw)
    g.contype, g.conaffinity = ENV_CONTYPE, ENV_CONAFFINITY
    return g


def add_open_box(parent: mujoco.MjsBody, name: str, centre, inner: tuple[float, float], wall_height: float,
                 floor_z: float, floor_thickness: float, rgba, wall: float = 0.006) -> None:
    """A floor plate and four walls: inner size (x, y) m, floor top at floor_z, walls wall_height above it."""
    body = parent.add_body(name=name, pos=[centre[0], centre[1], 0.0])
    lx, ly = inner[0] / 2, inner[1] / 2
    env_geom(body, name=f"{name}_floor", type=mujoco.mjtGeom.mjGEOM_BOX,
             size=[lx + wall, ly + wall, floor_thickness / 2], pos=[0, 0, floor_z - floor_thickness / 2], rgba=rgba)
    zc, hh = floor_z + wall_height / 2, wall_height / 2
    darker = [c * 0.85 for c in rgba[:3]] + [rgba[3]]
    for side, (pos, size) in {"px": ([lx + wall / 2, 0, zc], [wall / 2, ly + wall, hh]),
                              "nx": ([-lx - wall / 2, 0, zc], [wall / 2, ly + wall, hh]),
                              "py": ([0, ly + wall / 2, zc], [lx, wall / 2, hh]),
                              "ny": ([0, -ly - wall / 2, zc], [lx, wall / 2, hh])}.items():
        env_geom(body, name=f"{name}_wall_{side}", type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos, rgba=darker)


def in_box(point, centre, inner, floor_z: float, top: float) -> bool:
    """Whether a world point lies inside an open box's inner volume up to `top` m above its floor."""
    return (abs(point[0] - centre[0]) < inner[0] / 2 and abs(point[1] - centre[1]) < inner[1] / 2
            and floor_z - 0.002 < point[2] < floor_z + top)


class Workcell(abc.ABC):
    """Base of the workcells.  Subclasses set the class attributes and build their geometry.

    pick_centre, pick_half: (2,) centre and half-size of the area the parts are dropped into, m.
    floor_z: height of the surface the parts rest on, m.  camera_yaw: rotation of the top camera
    about the vertical, rad (0: image +u = world +x, +v = world -y).  floor_geoms: geoms the
    fingertips may touch without a COLLISION.
    """

    pick_centre = np.array([0.45, 0.0])
    pick_half = np.array([0.15, 0.11])
    floor_z = 0.01
    camera_yaw = 0.0
    floor_geoms: tuple[str, ...] = ("table",)
    ready_tcp: tuple[float, float, float] | None = None  # where the tool waits (tool down), m; None = home
    max_pile_height = np.inf  # m: a piled part's bottom stays at most this far above the floor
    pours = False  # parts are poured in from a hopper (hopper()) in random orientations, not laid down
    rolling_friction = 0.0005  # m: the parts' rolling friction in this cell (sim/spec_build.py)

    def __init__(self, config) -> None:
        self.config = config

    # ---- geometry -----------------------------------------------------------------
    @abc.abstractmethod
    def build(self, spec: mujoco.MjSpec) -> None:
        """Add the workcell's geometry (and no camera: the scene adds those) to the spec."""

    def top_camera_position(self) -> np.ndarray:
        """(3,) designed position of the fixed camera: camera_height above the pick area's centre, m."""
        return np.array([*self.pick_centre, self.floor_z + self.config.camera_height])

    def top_camera_quat(self, yaw_jitter: float = 0.0, tilt=(0.0, 0.0)) -> np.ndarray:
        """(w, x, y, z) MuJoCo orientation of the fixed camera looking straight down along camera_yaw,
        then tilted by `tilt` rad about its x and y axes."""
        yaw = self.camera_yaw + yaw_jitter
        q = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
        for axis, angle in zip((0, 1), tilt, strict=False):
            r = np.zeros(4)
            r[0], r[1 + axis] = np.cos(angle / 2), np.sin(angle / 2)
            out = np.zeros(4)
            mujoco.mju_mulQuat(out, q, r)
            q = out
        return q

    def add_top_camera(self, spec: mujoco.MjSpec, pos, yaw_jitter: float = 0.0, tilt=(0.0, 0.0)) -> None:
        """The fixed eye-to-hand camera at `pos` (world m), oriented as top_camera_quat."""
        spec.worldbody.add_camera(name=TOP_CAMERA, pos=list(pos), quat=self.top_camera_quat(yaw_jitter, tilt).tolist(),
                                  fovy=self.config.fovy)

    # ---- behaviour ----------------------------------------------------------------
    def holds(self, xy, radius: float) -> bool:
        """Whether a footprint circle (world xy, radius m) lies inside the pick area's walls (drawn layouts
        are kept only where it does; the square pick area is the default)."""
        return True

    def hopper(self) -> tuple[np.ndarray, np.ndarray]:
        """(centre, half-size) of the column parts are poured from, world xy m (a cell that pours)."""
        raise NotImplementedError(f"{type(self).__name__} does not pour parts")

    def reachable(self, point) -> bool:
        """Whether a tool can get at a part at this world point (the drum's lid hides some)."""
        return True

    def extraction(self, tip_world: np.ndarray) -> list[np.ndarray]:
        """Tool-tip waypoints (world, m) that take a part up and out after it is grasped."""
        return [tip_world + [0.0, 0.0, 0.12]]

    approach_clearance_z = 0.0  # m: the approach starts with the tool tip at least this high
    transport_height = 0.0  # m: the least tool height while carrying a part (the executor's own if higher)
    max_tool_tilt_deg = 90.0  # largest tilt of a suction approach from the vertical

    def extracted(self, scene, part) -> bool:
        """Whether a lifted part is out of whatever holds it (the drum)."""
        return True

    def surface_velocity(self) -> np.ndarray:
        """(3,) velocity of the surface the parts ride on, m/s (a running belt)."""
        return np.zeros(3)

    def wants(self, class_name: str) -> bool:
        """Whether this cell's task picks parts of this class (sorting cells skip some)."""
        return True

    def in_pick_area(self, point) -> bool:
        c, h = self.pick_centre, self.pick_half
        return abs(point[0] - c[0]) < h[0] + 0.01 and abs(point[1] - c[1]) < h[1] + 0.01 and \
            point[2] < self.floor_z + 0.05

    @abc.abstractmethod
    def place_target(self, scene, part, class_name: str) -> PlaceTarget:
        """Where a held part the detector saw as `class_name` goes."""

    @abc.abstractmethod
    def judge_place(self, scene, part) -> str | None:
        """None where the released part is where the task wants it, else the reason it is not."""


@dataclass(frozen=True)
class DropBox:
    """One open box every picked part is dropped into.  centre: (2,) world xy, m.  size: inner (x, y), m.
    floor_z: floor top, m.  depth: how high above the floor a part still counts as in it, m.
    release_z: fingertip (or needle tip) height at release, m.  name: for the failure reason."""

    centre: np.ndarray
    size: tuple[float, float]
    floor_z: float
    depth: float
    release_z: float
    name: str

    def place_target(self) -> PlaceTarget:
        return PlaceTarget(xy=np.array(self.centre, dtype=float), release_z=self.release_z)

    def judge(self, point) -> str | None:
        if in_box(point, self.centre, self.size, self.floor_z, self.depth):
            return None
        return f"released part did not land in the {self.name}"


class DropBoxTarget:
    """Workcell behaviour for a task that drops every part into `self.drop_box`."""

    drop_box: DropBox

    def place_target(self, scene, part, class_name: str) -> PlaceTarget:
        return self.drop_box.place_target()

    def judge_place(self, scene, part) -> str | None:
        return self.drop_box.judge(scene.part_point(part))
