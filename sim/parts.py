"""Part types: collision primitives, resting pose, grasp frame, tool and material of one kind of part.

A part frame is the frame its primitives are given in.  `rest` says how the part lies
when dropped:
- "side": the local +z axis (a screw's or a bit's axis) lies horizontal;
- "upright": the local +z axis stands vertical (washers, clips, cans);
- "flat": the part frame as given, +z up (terminals, brackets, connectors).
The long axis is local +z for "side"/"upright" parts and local +x for "flat" parts.
`jaw` says where the two fingers close: "across" the long axis, "along" it, or "free"
(any horizontal jaw while the part stands upright: a washer).

Units: metres, kilograms, radians.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import trimesh

from binpick.sim.classes import class_id
from binpick.sim.errors import ConfigError
from binpick.sim.materials import Material, material

RESTS = ("side", "upright", "flat")
JAWS = ("across", "along", "free")
TOOLS = ("fingers", "suction")
KINDS = ("cylinder", "box", "hexprism", "annulus", "convex")
IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)
HEAP_MAX_SIZE_M = 0.055  # m: larger parts (household objects) are not poured into heaps


def quat_about(axis: str, angle: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by `angle` rad about the named part axis."""
    s = math.sin(angle / 2)
    return {"x": (math.cos(angle / 2), s, 0.0, 0.0), "y": (math.cos(angle / 2), 0.0, s, 0.0),
            "z": (math.cos(angle / 2), 0.0, 0.0, s)}[axis]


def _quat_matrix(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


@dataclass(frozen=True, kw_only=True)
class Primitive:
    """One collision primitive in the part frame.

    kind: "cylinder" (size = radius, half-length along its z), "box" (size = half-extents) or
    "hexprism" (size = corner radius, half-length; a convex mesh: a screwdriver bit's shank),
    "annulus" (size = inner radius, outer radius, half-thickness; drawn only, never collided) or
    "convex" (a convex hull of `vertices`, (N, 3) m in the primitive's frame: one piece of a mesh part's
    convex decomposition; size = its bounding half-extents).
    pos: (3,) centre, metres.  quat: (w, x, y, z) orientation in the part frame.
    """

    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float] = IDENTITY_QUAT
    vertices: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"primitive kind {self.kind!r} is not one of {KINDS}")
        if (self.kind == "convex") != (self.vertices is not None):
            raise ConfigError("a convex primitive, and only it, is given by vertices")
        if len(self.size) != (3 if self.kind in ("box", "annulus", "convex") else 2) or min(self.size) <= 0:
            raise ConfigError(f"{self.kind} size {self.size} has the wrong length or a non-positive entry")

    @property
    def volume(self) -> float:
        if self.kind == "cylinder":
            return math.pi * self.size[0] ** 2 * 2 * self.size[1]
        if self.kind == "annulus":
            return math.pi * (self.size[1] ** 2 - self.size[0] ** 2) * 2 * self.size[2]
        if self.kind == "hexprism":
            return 1.5 * math.sqrt(3.0) * self.size[0] ** 2 * 2 * self.size[1]
        if self.kind == "convex":
            return float(self.mesh_local().volume)
        return 8 * self.size[0] * self.size[1] * self.size[2]

    def corners(self) -> np.ndarray:
        """(8, 3) corners of the primitive's bounding box in the part frame."""
        if self.kind in ("box", "convex"):
            hx, hy, hz = self.size
        elif self.kind == "annulus":
            hx, hy, hz = self.size[1], self.size[1], self.size[2]
        elif self.kind == "hexprism":  # flats at +-x (see hexprism_mesh)
            hx, hy, hz = self.size[0] * math.sqrt(3.0) / 2, self.size[0], self.size[1]
        else:
            hx, hy, hz = self.size[0], self.size[0], self.size[1]
        local = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return local @ _quat_matrix(self.quat).T + np.asarray(self.pos)

    def mesh_local(self) -> trimesh.Trimesh:
        """Mesh of the primitive in its own frame (centred, along its z)."""
        if self.kind == "box":
            return trimesh.creation.box(extents=[2 * s for s in self.size])
        if self.kind == "cylinder":
            return trimesh.creation.cylinder(radius=self.size[0], height=2 * self.size[1], sections=32)
        if self.kind == "annulus":
            return trimesh.creation.annulus(r_min=self.size[0], r_max=self.size[1], height=2 * self.size[2],
                                            sections=48)
        if self.kind == "convex":
            return trimesh.convex.convex_hull(self.vertices)
        return hexprism_mesh(self.size[0], self.size[1])

    @functools.cached_property
    def local_vertices_faces(self) -> tuple[list[float], list[int]]:
        """mesh_local() as MjSpec mesh data (flat vertex coordinates, m; flat face indices), made once."""
        return mesh_vertices_faces(self.mesh_local())

    def mesh(self) -> trimesh.Trimesh:
        """Visual mesh of the primitive in the part frame."""
        m = self.mesh_local()
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = _quat_matrix(self.quat), self.pos
        m.apply_transform(T)
        return m


def mesh_vertices_faces(mesh: trimesh.Trimesh) -> tuple[list[float], list[int]]:
    """A mesh as MjSpec's uservert / userface lists: (3 V,) float32 coordinates, m, and (3 F,) int32 indices."""
    return (np.asarray(mesh.vertices, dtype=np.float32).ravel().tolist(),
            np.asarray(mesh.faces, dtype=np.int32).ravel().tolist())


def hexprism_mesh(corner_radius: float, half_length: float) -> trimesh.Trimesh:
    """A hexagonal prism along z, flats parallel to the x axis (so it rests on a flat)."""
    angles = np.pi / 6 + np.arange(6) * np.pi / 3
    ring = np.column_stack([corner_radius * np.cos(angles), corner_radius * np.sin(angles)])
    verts = np.vstack([np.column_stack([ring, np.full(6, -half_length)]),
                       np.column_stack([ring, np.full(6, half_length)])])
    return trimesh.convex.convex_hull(verts)


@dataclass(frozen=True, kw_only=True)
class PartType:
    """One part type of the catalog.

    name: unique type name, e.g. "screw_M4x16".  standard: the standard (or the source) of the sizes.
    class_name: detection class.  primitives: collision shape in the part frame.
    rest, jaw: see the module docstring.  grasp_point: (3,) grasp centre in the part frame, m.
    grasp_width: jaw opening that just touches the part at the grasp, m.
    material: name in sim.materials.  mass_kg: the real mass where it is not solid material
    (a can, a cup); None = volume x density.  solid_volume: the real part's volume, m^3, where the
    primitives overlap (a washer's ring boxes); None = the primitives' volume.
    tool: "fingers" or "suction".  pick: a sorting scene picks this type (False = skip it).
    deformable: a soft body (a MuJoCo flex with trilinear nodes) instead of a rigid body; its single
    box primitive gives the rest size, and the grasp point is the centroid of its vertices.
    extra_visuals: primitives drawn but not collided (details that only the camera sees).
    draw_collision: draw the collision primitives too (False where extra_visuals replace them: a
    washer's round annulus instead of its ring of boxes).
    visual: a mesh drawn instead of the primitives (a mesh part's own surface, part frame, m), or None.
    inertia: the body's mass properties where they are known exactly (a mesh part's, from its surface):
    (com (3,) m, principal moments (3,) kg m^2, principal axes as a quaternion (w, x, y, z)); None = from
    the collision primitives.
    """

    name: str
    standard: str
    class_name: str
    primitives: tuple[Primitive, ...]
    rest: str
    jaw: str
    grasp_point: tuple[float, float, float]
    grasp_width: float
    material: str
    mass_kg: float | None = None
    solid_volume: float | None = None
    tool: str = "fingers"
    pick: bool = True
    extra_visuals: tuple[Primitive, ...] = ()
    draw_collision: bool = True
    deformable: bool = False
    visual: trimesh.Trimesh | None = field(default=None, repr=False, compare=False)
    inertia: tuple | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.primitives:
            raise ConfigError(f"part type {self.name!r} needs at least one primitive")
        if any(p.kind == "annulus" for p in self.primitives):
            raise ConfigError(f"part type {self.name!r}: an annulus is drawn only; collide with a ring of boxes")
        for key, value, valid in (("rest", self.rest, RESTS), ("jaw", self.jaw, JAWS), ("tool", self.tool, TOOLS)):
            if value not in valid:
                raise ConfigError(f"part type {self.name!r}: {key} {value!r} is not one of {valid}")
        material(self.material)
        class_id(self.class_name)
        if self.deformable and (len(self.primitives) != 1 or self.primitives[0].kind != "box"):
            raise ConfigError(f"part type {self.name!r}: a deformable part is given by one box primitive")
        if self.tool == "fingers" and not 0.0 < self.grasp_width <= 0.085:
            raise ConfigError(f"part type {self.name!r}: grasp_width {self.grasp_width} m is outside the 0-85 mm "
                              "stroke")

    @property
    def class_id(self) -> int:
        return class_id(self.class_name)

    # ---- geometry ------------------------------------------------------------------
    @property
    def long_axis(self) -> np.ndarray:
        """(3,) the long axis in the part frame."""
        return np.array([1.0, 0.0, 0.0]) if self.rest == "flat" else np.array([0.0, 0.0, 1.0])

    @property
    def rest_quat(self) -> np.ndarray:
        """(w, x, y, z) rotation from the part frame to its resting orientation (before the yaw)."""
        if self.rest == "side":  # local z -> world x
            return np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0])
        return np.array(IDENTITY_QUAT)

    def corners(self) -> np.ndarray:
        """(8N, 3) bounding-box corners of every primitive, part frame."""
        return np.vstack([p.corners() for p in self.primitives])

    def rest_extents(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) (3,) bounds of the part in its resting orientation (part origin at 0)."""
        lo, hi = self._rest_bounds
        return lo.copy(), hi.copy()

    @functools.cached_property
    def _rest_bounds(self) -> tuple[np.ndarray, np.ndarray]:  # layouts ask for them thousands of times a scene
        pts = self.corners() @ _quat_matrix(self.rest_quat).T
        return pts.min(axis=0), pts.max(axis=0)

    @property
    def footprint_radius(self) -> float:
        """Radius of the circle about the footprint centre that holds the resting part, m."""
        lo, hi = self.rest_extents()
        return float(np.hypot(*(hi[:2] - lo[:2])) / 2)

    @property
    def height(self) -> float:
        """Height of the resting part, m."""
        lo, hi = self.rest_extents()
        return float(hi[2] - lo[2])

    @functools.cached_property
    def bounding_centre(self) -> np.ndarray:
        """(3,) centre of the primitives' bounding box, part frame, m (a poured part turns about it)."""
        pts = self.corners()
        return (pts.min(axis=0) + pts.max(axis=0)) / 2

    @functools.cached_property
    def bounding_radius(self) -> float:
        """Radius of the sphere about bounding_centre that holds the part in any orientation, m."""
        return float(np.linalg.norm(self.corners() - self.bounding_centre, axis=1).max())

    @property
    def heapable(self) -> bool:
        """Whether the part is poured into heaps: a rigid small part for the fingers (HEAP_MAX_SIZE_M across at
        most), whatever way up it lands."""
        return not self.deformable and self.tool == "fingers" and 2 * self.bounding_radius <= HEAP_MAX_SIZE_M

    def visual_mesh(self) -> trimesh.Trimesh:
        """One visual mesh of the whole part in the part frame (trimesh)."""
        if self.visual is not None:
            return self.visual.copy()
        drawn = (*(self.primitives if self.draw_collision else ()), *self.extra_visuals)
        return trimesh.util.concatenate([p.mesh() for p in drawn])

    @functools.cached_property
    def visual_vertices_faces(self) -> tuple[list[float], list[int]]:
        """visual_mesh() as MjSpec mesh data, made once per part type (a scene build adds it to every spec)."""
        return mesh_vertices_faces(self.visual_mesh())

    # ---- mass ---------------------------------------------------------------------
    @property
    def look(self) -> Material:
        return material(self.material)

    @property
    def primitive_volume(self) -> float:
        """Summed volume of the collision primitives, m^3 (overlaps counted twice)."""
        return sum(p.volume for p in self.primitives)

    @property
    def volume(self) -> float:
        """Volume of the real part, m^3."""
        return self.solid_volume if self.solid_volume is not None else self.primitive_volume

    @property
    def mass(self) -> float:
        """Mass in kg."""
        return self.mass_kg if self.mass_kg is not None else self.volume * self.look.density

    @property
    def collision_density(self) -> float:
        """Density (kg/m^3) to give the collision primitives so that the body has the real mass."""
        return self.mass / self.primitive_volume
