"""What a scene is built of, added to a mujoco.MjSpec: the environment (light, cameras), parts (rigid
meshes or soft bags), occluders, the suction needle, the wrist camera and randomized surfaces; and the
rest pose of a part.  sim/scene.py calls these while it builds a seed's scene."""

from __future__ import annotations

import mujoco
import numpy as np

from binpick.sim.cells.base import ENV_CONAFFINITY, ENV_CONTYPE
from binpick.sim.config import SceneConfig
from binpick.sim.parts import PartType

SUCTION_SITE = "suction_tip"
OCCLUDER_GROUP = 4  # occlusion strips: drawn in colour and segmentation, not seen by the depth camera
VIEW_CAMERA = "view"
WRIST_CAMERA = "wrist"
WRIST_CAMERA_POS = (0.0, 0.065, 0.03)  # m in the gripper body frame, beside the palm, looking down the tool axis
SUCTION_TIP_Z = 0.245  # m in the gripper body frame: the needle's tip, 115 mm beyond the fingertips


FLEX_NODE_SUFFIXES = tuple(f"{a}_{b}_{c}" for a in (0, 1) for b in (0, 1) for c in (0, 1))


def quat_mul(a, b) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return out


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def rest_pose(pt: PartType, xy, yaw: float, bottom_z: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and quaternion (w, x, y, z) of the part frame for a part resting with its footprint
    centred on world `xy`, long axis at `yaw` rad, lowest point at `bottom_z` m."""
    lo, hi = pt.rest_extents()
    quat = quat_mul(yaw_quat(yaw), pt.rest_quat)
    c, s = np.cos(yaw), np.sin(yaw)
    mid = (lo + hi) / 2
    offset = np.array([c * mid[0] - s * mid[1], s * mid[0] + c * mid[1], lo[2]])
    return np.array([xy[0], xy[1], bottom_z]) - offset, quat


def poured_pose(pt: PartType, xy, bottom_z: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Position and quaternion (w, x, y, z) of a part falling from a hopper: a uniformly drawn orientation,
    its bounding sphere centred over world `xy` with its lowest point at `bottom_z` m."""
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    centre = np.array([xy[0], xy[1], bottom_z + pt.bounding_radius])
    return centre - R.reshape(3, 3) @ pt.bounding_centre, quat


def add_environment(spec: mujoco.MjSpec, config: SceneConfig, rng: np.random.Generator) -> dict:
    """Options, lights, table and view camera; returns the light's draws (level, direction)."""
    spec.option.timestep = config.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SPECULATIVE
    spec.visual.global_.offwidth = max(config.width, 640)
    spec.visual.global_.offheight = max(config.height, 480)
    spec.visual.quality.offsamples = 4 if config.quality else 0
    spec.visual.quality.shadowsize = 4096 if config.quality else 0
    spec.stat.extent = 1.5
    spec.stat.center = [0.3, 0.0, 0.2]
    rnd = config.randomize  # draws only for what is randomized, so other scenes keep their layouts
    key = float(rng.choice(rnd.light_levels)) if rnd.light_levels else config.light
    # the level scales every light, the ambient headlight too: at 0.4 the image is 40% as bright
    spec.visual.headlight.ambient = [0.25 * key] * 3
    spec.visual.headlight.diffuse = [0.2 * key] * 3
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    direction = [0.0, -0.2, -1.0]
    if rnd.light_dir_deg:
        tilt, azimuth = np.radians(rnd.light_dir_deg) * np.sqrt(rng.uniform()), rng.uniform(-np.pi, np.pi)
        direction = [np.sin(tilt) * np.cos(azimuth), -0.2 + np.sin(tilt) * np.sin(azimuth), -1.0]
    wb = spec.worldbody
    wb.add_light(name="key", pos=[0.45, 0.3, 1.6], dir=direction, diffuse=[0.75 * key] * 3,
                 specular=[0.2 * key] * 3, castshadow=config.quality)
    wb.add_light(name="fill", pos=[-0.5, -0.5, 1.5], dir=[0.4, 0.3, -1.0], diffuse=[0.15 * key] * 3,
                 specular=[0.0] * 3, castshadow=False)
    table = wb.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.8, 0.8, 0.02], pos=[0.3, 0.0, -0.02],
                        rgba=[0.45, 0.42, 0.38, 1])
    table.contype, table.conaffinity = ENV_CONTYPE, ENV_CONAFFINITY
    wb.add_camera(name=VIEW_CAMERA, pos=[1.25, -0.9, 0.85], xyaxes=[0.6, 0.8, 0, -0.35, 0.26, 0.9], fovy=45)
    return {"light_level": key, "light_dir": [float(x) for x in direction]}


def add_suction_needle(spec: mujoco.MjSpec) -> None:
    """S2's needle gripper: a thin suction needle from the palm past the (open) fingers."""
    gripper = spec.body("gripper")
    g = gripper.add_geom(name="needle", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0.05, 0, 0, SUCTION_TIP_Z],
                         size=[0.005, 0, 0], rgba=[0.8, 0.8, 0.82, 1], density=0.0, group=2)
    g.contype, g.conaffinity = 2, 1
    gripper.add_site(name=SUCTION_SITE, pos=[0, 0, SUCTION_TIP_Z], size=[0.003, 0, 0], group=4)


def bag_xml(index: int, pt: PartType, rgba: np.ndarray, centre: np.ndarray, yaw: float) -> tuple[str, str]:
    """MJCF of a soft bag: a box flex with trilinear nodes (24 DOF) kept in shape by a strain equality,
    and one inactive suction `connect` per node, switched on by the executor.  Returns (worldbody
    element, equality elements).  (MjSpec has no flexcomp; attaching a parsed flexcomp flattens its
    grid in MuJoCo 4.0.1, so the scene is compiled from XML where it holds bags.)"""
    half = np.array(pt.primitives[0].size)
    q = yaw_quat(yaw)
    name = f"part{index}_b"
    body = f"""
    <flexcomp name="{name}" type="grid" count="3 3 2" spacing="{half[0]} {half[1]} {2 * half[2]}" radius="0.003"
              pos="{centre[0]} {centre[1]} {centre[2]}" quat="{q[0]} {q[1]} {q[2]} {q[3]}" mass="{pt.mass}" dim="3"
              dof="trilinear" rgba="{' '.join(f'{c:.3f}' for c in rgba)}">
      <contact condim="3" solref="0.004 1" selfcollide="none" contype="{ENV_CONTYPE}" conaffinity="{ENV_CONAFFINITY}"
               friction="0.9"/>
      <edge equality="strain" solref="0.01 1"/>
    </flexcomp>"""
    eqs = "".join(f'\n    <connect name="{name}_suction_{sfx}" body1="gripper" body2="{name}_{sfx}" anchor="0 0 0" '
                  f'active="false" solref="0.01 1"/>' for sfx in FLEX_NODE_SUFFIXES)
    return body, eqs


def compile_with_bags(spec: mujoco.MjSpec, bags: list[tuple[str, str]]) -> mujoco.MjModel:
    xml = spec.to_xml()
    i = xml.rindex("</worldbody>")
    xml = xml[:i] + "".join(b for b, _ in bags) + "\n  " + xml[i:]
    i = xml.rindex("</mujoco>")
    xml = xml[:i] + "  <equality>" + "".join(e for _, e in bags) + "\n  </equality>\n" + xml[i:]
    return mujoco.MjSpec.from_string(xml).compile()


def randomize_surfaces(spec: mujoco.MjSpec, floor_geoms: tuple[str, ...], rng: np.random.Generator) -> dict:
    """A drawn colour and a speckled texture (random dots of another drawn colour) for the table and the
    floors parts lie on; returns the draws (geom -> base colour, dot colour, dot density)."""
    drawn = {}
    for name in floor_geoms:
        geom = spec.geom(name)
        if geom is None:
            continue
        base, dots = rng.uniform(0.15, 0.75, 3), rng.uniform(0.1, 0.9, 3)
        density = float(rng.uniform(0.02, 0.2))
        drawn[name] = [base.round(4).tolist(), dots.round(4).tolist(), round(density, 4)]
        spec.add_texture(name=f"{name}_texture", type=mujoco.mjtTexture.mjTEXTURE_2D,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT, width=256, height=256, rgb1=base.tolist(),
                         rgb2=base.tolist(), mark=mujoco.mjtMark.mjMARK_RANDOM, random=density,
                         markrgb=dots.tolist())
        mat = spec.add_material(name=f"{name}_material", texrepeat=[4, 4], texuniform=True)
        textures = list(mat.textures)
        textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = f"{name}_texture"
        mat.textures = textures
        geom.material = mat.name
        geom.rgba = [1.0, 1.0, 1.0, 1.0]
    return drawn


def add_wrist_camera(spec: mujoco.MjSpec, fovy: float) -> None:
    gripper = spec.body("gripper")
    gripper.add_camera(name=WRIST_CAMERA, pos=list(WRIST_CAMERA_POS), quat=[0.0, 1.0, 0.0, 0.0], fovy=fovy)


def mesh_name(spec: mujoco.MjSpec, name: str, vertices_faces: tuple[list[float], list[int]]) -> str:
    """The spec's mesh `name`, added from vertices_faces (parts.mesh_vertices_faces) the first time it is asked
    for."""
    if spec.mesh(name) is None:
        m = spec.add_mesh(name=name)
        m.uservert, m.userface = vertices_faces
    return name


def add_part(spec: mujoco.MjSpec, index: int, pt: PartType, rgba: np.ndarray, occluder: bool = False,
             rolling_friction: float = 0.0005) -> None:
    """A rigid part's body: its collision primitives (group 3), its visual mesh (group 2) and, with `occluder`,
    a drawn-only paper strip (occluder_name(index), in OCCLUDER_GROUP; no contacts, no mass) that
    sim/occlusion.py sizes and places after settling (until then a speck inside the part)."""
    look = pt.look
    mat = spec.add_material(name=f"part{index}_mat", rgba=rgba.tolist(), specular=look.specular,
                            shininess=look.shininess, reflectance=look.reflectance)
    body = spec.worldbody.add_body(name=f"part{index}")
    body.add_freejoint(name=f"part{index}_free")
    for k, prim in enumerate(pt.primitives):
        kw = dict(name=f"part{index}_c{k}", pos=list(prim.pos), quat=list(prim.quat), density=pt.collision_density,
                  group=3, condim=6, friction=[0.5, 0.01, rolling_friction], solref=[0.002, 1.0],
                  solimp=[0.95, 0.99, 0.0005, 0.5, 2], rgba=rgba.tolist())
        if prim.kind == "hexprism":
            mesh = mesh_name(spec, f"hex_{prim.size[0]:.5f}_{prim.size[1]:.5f}", prim.local_vertices_faces)
            g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh, **kw)
        elif prim.kind == "convex":  # a piece of a mesh part's convex decomposition
            g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh_name(spec, f"{pt.name}_hull{k}",
                                                                                  prim.local_vertices_faces), **kw)
        elif prim.kind == "cylinder":
            g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[*prim.size, 0.0], **kw)
        else:
            g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(prim.size), **kw)
        g.contype, g.conaffinity = ENV_CONTYPE, ENV_CONAFFINITY
    if pt.inertia is not None:  # a mesh part: the mass properties of its surface, not of its hulls
        com, moments, axes = pt.inertia
        body.explicitinertial = True
        body.mass, body.ipos, body.inertia, body.iquat = pt.mass, list(com), list(moments), list(axes)
    body.add_geom(name=f"part{index}_v", type=mujoco.mjtGeom.mjGEOM_MESH,
                  meshname=mesh_name(spec, f"visual_{pt.name}", pt.visual_vertices_faces), contype=0, conaffinity=0,
                  group=2, density=0.0, material=mat.name)
    if occluder:
        body.add_geom(name=occluder_name(index), type=mujoco.mjtGeom.mjGEOM_BOX, size=[1e-5] * 3, contype=0,
                      conaffinity=0, group=OCCLUDER_GROUP, density=0.0, rgba=[0.92, 0.88, 0.72, 1.0])


def occluder_name(index: int) -> str:
    """The name of part `index`'s occluding strip (SceneConfig.occlusion)."""
    return f"part{index}_occluder"


CLUTTER_KINDS = ("label", "cable")


def add_clutter(spec: mujoco.MjSpec, index: int, rng: np.random.Generator) -> tuple[str, float]:
    """A light occluder: a paper label (thin box) or a piece of cable (capsule).  Returns (kind, radius m)."""
    body = spec.worldbody.add_body(name=f"clutter{index}")
    body.add_freejoint(name=f"clutter{index}_free")
    kind = CLUTTER_KINDS[int(rng.integers(0, 2))]
    if kind == "label":
        size = [rng.uniform(0.010, 0.018), rng.uniform(0.007, 0.012), 0.0004]
        g = body.add_geom(name=f"clutter{index}_g", type=mujoco.mjtGeom.mjGEOM_BOX, size=size, density=700.0,
                          rgba=[0.95, 0.95, rng.uniform(0.6, 0.95), 1], group=2)
        radius = float(np.hypot(size[0], size[1]))
    else:
        half = rng.uniform(0.02, 0.035)
        colour = [[0.1, 0.1, 0.1, 1], [0.15, 0.3, 0.7, 1], [0.7, 0.15, 0.1, 1]][int(rng.integers(0, 3))]
        g = body.add_geom(name=f"clutter{index}_g", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.0018, half, 0],
                          quat=[np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0], density=1400.0, rgba=colour, group=2)
        radius = half + 0.002
    g.contype, g.conaffinity = ENV_CONTYPE, ENV_CONAFFINITY
    g.condim, g.friction = 4, [0.7, 0.01, 0.0005]
    return kind, radius


def add_top_camera(spec: mujoco.MjSpec, cell, randomize, look_rng: np.random.Generator) -> dict:
    """The workcell's top camera, jittered by randomize.camera_mm / camera_deg (draws from look_rng);
    returns the draws (camera_offset_mm, camera_angles_deg)."""
    cam_pos = cell.top_camera_position()
    angles = np.zeros(3)
    if randomize.camera_mm or randomize.camera_deg:
        cam_pos += look_rng.uniform(-1, 1, 3) * randomize.camera_mm / 1000
        angles = look_rng.uniform(-1, 1, 3) * np.radians(randomize.camera_deg)
    cell.add_top_camera(spec, cam_pos, yaw_jitter=angles[2], tilt=(angles[0], angles[1]))
    return {"camera_offset_mm": [float(x) for x in 1000 * (cam_pos - cell.top_camera_position())],
            "camera_angles_deg": [float(x) for x in np.degrees(angles)]}


def add_parts(spec: mujoco.MjSpec, layout, rng: np.random.Generator, colours: bool,
              occluders: bool = False, rolling_friction: float = 0.0005) -> tuple[list, list]:
    """Every part of the layout, tinted by a draw from rng (per channel where colours are randomized, and
    for wash bags); rigid ones into the spec (each with its occluding strip where `occluders`, and this rolling
    friction, m), soft ones as bag XML.  Returns (bags, part RGB drawn)."""
    bags, part_rgb = [], []
    for i, (pt, xy, yaw, bottom) in enumerate(layout):
        look = pt.look
        spread = look.colour_jitter * (2.0 if colours else 1.0)
        per_channel = colours or pt.deformable  # wash bags come in many colours
        tint = rng.uniform(-spread, spread, 3) if per_channel else np.full(3, rng.uniform(-spread, spread))
        rgba = np.clip(np.array(look.rgba) + [*tint, 0.0], 0.0, 1.0)
        part_rgb.append([round(float(c), 4) for c in rgba[:3]])
        if pt.deformable:
            bags.append(bag_xml(i, pt, rgba, np.array([xy[0], xy[1], bottom + pt.height / 2]), yaw))
        else:
            add_part(spec, i, pt, rgba, occluders, rolling_friction)
    return bags, part_rgb
