"""A seeded scene: the arm, a workcell, parts and occluders, built with mujoco.MjSpec.

World frame: z up, the table top at z = 0, the robot base at the origin.  `reset(seed)`
draws everything from the seed (layout, colours, light, camera jitter), compiles, drops
and settles the parts.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim import robot
from sim.catalog import part_type
from sim.cells import make_workcell
from sim.cells.base import ENV_CONAFFINITY, ENV_CONTYPE, TOP_CAMERA
from sim.config import SceneConfig
from sim.errors import ConfigError, SimulationInvalid
from sim.parts import PartType
from sim.poses import tool_down_pose

VIEW_CAMERA = "view"
WRIST_CAMERA = "wrist"
PART_GAP = 0.006  # m, least clearance between parts' footprints at placement (apart, not piled)
PLACEMENT_TRIES = 2000  # rejection-sampling draws per part
WRIST_CAMERA_POS = (0.0, 0.065, 0.03)  # m in the gripper body frame, beside the palm, looking down the tool axis
SUCTION_TIP_Z = 0.245  # m in the gripper body frame: the needle's tip, 115 mm beyond the fingertips
SUCTION_SITE = "suction_tip"
FLEX_NODE_SUFFIXES = tuple(f"{a}_{b}_{c}" for a in (0, 1) for b in (0, 1) for c in (0, 1))
SETTLE_REDRAWS = 3  # a scene that blows up while settling is drawn again this many times (datagen, gym reset)
OBSERVE_HEIGHT = 0.50  # m, TCP height of the eye-in-hand observation pose


@dataclass(frozen=True)
class PartInstance:
    """One part in the scene.  index: instance id used in segmentation (0-based).

    A rigid part is one body (body_id) with its geoms; a deformable part is a flex (flex_id) whose
    trilinear nodes are bodies (node_body_ids, body_id = the first) and which has no geoms."""

    index: int
    type: PartType
    body_id: int
    geom_ids: tuple[int, ...]
    flex_id: int = -1
    node_body_ids: tuple[int, ...] = ()

    @property
    def deformable(self) -> bool:
        return self.flex_id >= 0


def _quat_mul(a, b) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return out


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def rest_pose(pt: PartType, xy, yaw: float, bottom_z: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and quaternion (w, x, y, z) of the part frame for a part resting with its footprint
    centred on world `xy`, long axis at `yaw` rad, lowest point at `bottom_z` m."""
    lo, hi = pt.rest_extents()
    quat = _quat_mul(_yaw_quat(yaw), pt.rest_quat)
    c, s = np.cos(yaw), np.sin(yaw)
    mid = (lo + hi) / 2
    offset = np.array([c * mid[0] - s * mid[1], s * mid[0] + c * mid[1], lo[2]])
    return np.array([xy[0], xy[1], bottom_z]) - offset, quat


def _add_environment(spec: mujoco.MjSpec, config: SceneConfig, rng: np.random.Generator) -> dict:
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
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.2, 0.2, 0.2]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.stat.extent = 1.5
    spec.stat.center = [0.3, 0.0, 0.2]
    rnd = config.randomize  # draws only for what is randomized, so other scenes keep their layouts
    key = float(rng.choice(rnd.light_levels)) if rnd.light_levels else config.light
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


def _add_suction_needle(spec: mujoco.MjSpec) -> None:
    """S2's needle gripper: a thin suction needle from the palm past the (open) fingers."""
    gripper = spec.body("gripper")
    g = gripper.add_geom(name="needle", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0.05, 0, 0, SUCTION_TIP_Z],
                         size=[0.005, 0, 0], rgba=[0.8, 0.8, 0.82, 1], density=0.0, group=2)
    g.contype, g.conaffinity = 2, 1
    gripper.add_site(name=SUCTION_SITE, pos=[0, 0, SUCTION_TIP_Z], size=[0.003, 0, 0], group=4)


def _bag_xml(index: int, pt: PartType, rgba: np.ndarray, centre: np.ndarray, yaw: float) -> tuple[str, str]:
    """MJCF of a soft bag: a box flex with trilinear nodes (24 DOF) kept in shape by a strain equality,
    and one inactive suction `connect` per node, switched on by the executor.  Returns (worldbody
    element, equality elements).  (MjSpec has no flexcomp; attaching a parsed flexcomp flattens its
    grid in MuJoCo 4.0.1, so the scene is compiled from XML where it holds bags.)"""
    half = np.array(pt.primitives[0].size)
    q = _yaw_quat(yaw)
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


def _compile_with_bags(spec: mujoco.MjSpec, bags: list[tuple[str, str]]) -> mujoco.MjModel:
    xml = spec.to_xml()
    i = xml.rindex("</worldbody>")
    xml = xml[:i] + "".join(b for b, _ in bags) + "\n  " + xml[i:]
    i = xml.rindex("</mujoco>")
    xml = xml[:i] + "  <equality>" + "".join(e for _, e in bags) + "\n  </equality>\n" + xml[i:]
    return mujoco.MjSpec.from_string(xml).compile()


def _randomize_surfaces(spec: mujoco.MjSpec, floor_geoms: tuple[str, ...], rng: np.random.Generator) -> dict:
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


def _add_wrist_camera(spec: mujoco.MjSpec, fovy: float) -> None:
    gripper = spec.body("gripper")
    gripper.add_camera(name=WRIST_CAMERA, pos=list(WRIST_CAMERA_POS), quat=[0.0, 1.0, 0.0, 0.0], fovy=fovy)


def _mesh_name(spec: mujoco.MjSpec, name: str, mesh) -> str:
    if spec.mesh(name) is None:
        m = spec.add_mesh(name=name)
        m.uservert = np.asarray(mesh.vertices, dtype=np.float32).ravel().tolist()
        m.userface = np.asarray(mesh.faces, dtype=np.int32).ravel().tolist()
    return name


def _add_part(spec: mujoco.MjSpec, index: int, pt: PartType, rgba: np.ndarray) -> None:
    look = pt.look
    mat = spec.add_material(name=f"part{index}_mat", rgba=rgba.tolist(), specular=look.specular,
                            shininess=look.shininess, reflectance=look.reflectance)
    body = spec.worldbody.add_body(name=f"part{index}")
    body.add_freejoint(name=f"part{index}_free")
    for k, prim in enumerate(pt.primitives):
        kw = dict(name=f"part{index}_c{k}", pos=list(prim.pos), quat=list(prim.quat), density=pt.collision_density,
                  group=3, condim=6, friction=[0.5, 0.01, 0.0005], solref=[0.002, 1.0],
                  solimp=[0.95, 0.99, 0.0005, 0.5, 2], rgba=rgba.tolist())
        if prim.kind == "hexprism":
            mesh = _mesh_name(spec, f"hex_{prim.size[0]:.5f}_{prim.size[1]:.5f}", prim.mesh_local())
            g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh, **kw)
        elif prim.kind == "cylinder":
            g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[*prim.size, 0.0], **kw)
        else:
            g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(prim.size), **kw)
        g.contype, g.conaffinity = ENV_CONTYPE, ENV_CONAFFINITY
    body.add_geom(name=f"part{index}_v", type=mujoco.mjtGeom.mjGEOM_MESH,
                  meshname=_mesh_name(spec, f"visual_{pt.name}", pt.visual_mesh()), contype=0, conaffinity=0,
                  group=2, density=0.0, material=mat.name)


CLUTTER_KINDS = ("label", "cable")


def step_physics(m: mujoco.MjModel, d: mujoco.MjData, steps: int, when: str) -> None:
    """`steps` MuJoCo steps.  A fatal MuJoCo error (an exploding contact set overflowing the arena,
    mj_stackAlloc) is SimulationInvalid, as a blow-up is: the state is beyond what the model can hold."""
    try:
        for _ in range(steps):
            mujoco.mj_step(m, d)
    except mujoco.FatalError as e:
        raise SimulationInvalid(f"simulation failed while {when}: {str(e).splitlines()[0]}") from None


def check_simulation(m: mujoco.MjModel, d: mujoco.MjData, when: str) -> None:
    """Raise SimulationInvalid where the state is non-finite or MuJoCo warned (it then resets the state
    itself, which would otherwise pass for parts at rest)."""
    bad = [mujoco.mjtWarning(i).name for i, w in enumerate(d.warning) if w.number]
    if bad or not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
        raise SimulationInvalid(f"simulation unstable while {when}: {', '.join(bad) or 'non-finite state'}")


def _add_clutter(spec: mujoco.MjSpec, index: int, rng: np.random.Generator) -> tuple[str, float]:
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


def start_tcp(config: SceneConfig, cell) -> np.ndarray | None:
    """Where the tool centre starts (world m, tool pointing down): above the pick area with the wrist camera
    over its centre, the workcell's ready position, or None (the arm's home pose)."""
    if config.camera_mount == "wrist":  # the camera, not the TCP, above the pick area
        offset = tool_down_pose(np.zeros(3), 0.0)[:3, :3] @ np.array(WRIST_CAMERA_POS)
        return np.array([*(cell.pick_centre - offset[:2]), OBSERVE_HEIGHT])
    return None if cell.ready_tcp is None else np.array(cell.ready_tcp, dtype=float)


class Scene:
    """A seeded scene.  `reset(seed)` rebuilds, drops and settles the parts."""

    def __init__(self, config: SceneConfig, start_qpos: np.ndarray | None = None) -> None:
        """start_qpos: the arm's joint angles at the start of every build (rad; controllers.start_pose solves
        them); None: home, for a UR5e that starts there."""
        self.config = config
        self.given_start_qpos = None if start_qpos is None else np.array(start_qpos, dtype=float)
        self.cell = make_workcell(config)
        self.camera = WRIST_CAMERA if config.camera_mount == "wrist" else TOP_CAMERA
        self.tool = part_type(config.part_types[0]).tool  # one tool per scene (the config checks it)
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None
        self.parts: list[PartInstance] = []
        self.clutter_body_ids: list[int] = []
        self.seed: int | None = None
        self.draws: dict = {}  # every randomized draw of the last build (light, camera jitter, colours, sensor seed)
        self.start_qpos = robot.HOME_QPOS.copy()
        self._renderer = None

    # ---- building -------------------------------------------------------------------
    def sample_layout(self, rng: np.random.Generator, tries: int = 8) -> list[tuple[PartType, np.ndarray, float,
                                                                                   float]]:
        """(type, footprint centre xy, yaw, bottom z) of every part, drawn from rng; an unlucky draw of
        large types is drawn again (up to `tries` times) before the parts are said not to fit."""
        cfg, cell = self.config, self.cell
        smallest = min(part_type(n).footprint_radius + PART_GAP / 2 for n in cfg.part_types)
        if not cfg.pile and cfg.parts * np.pi * smallest**2 > 4 * cell.pick_half.prod():
            raise ConfigError(f"{cfg.parts} parts cannot fit in the {cfg.workcell} pick area "
                              f"({2 * cell.pick_half[0]:.2f} x {2 * cell.pick_half[1]:.2f} m) even if all were the "
                              "smallest type; use fewer parts or a larger tray_size")
        for attempt in range(tries):
            try:
                return self._draw_layout(rng)
            except ConfigError:  # an unlucky draw: this one did not fit
                if attempt == tries - 1:
                    raise
        raise AssertionError("unreachable")

    def _draw_layout(self, rng: np.random.Generator) -> list[tuple[PartType, np.ndarray, float, float]]:
        cfg, cell = self.config, self.cell
        types = [part_type(cfg.part_types[i]) for i in rng.integers(0, len(cfg.part_types), size=cfg.parts)]
        half = cell.pick_half * (0.7 if cfg.pile else 1.0)
        placed: list[tuple[PartType, np.ndarray, float, float]] = []
        for pt in types:
            r = pt.footprint_radius
            lo, hi = cell.pick_centre - half + r + 0.004, cell.pick_centre + half - r - 0.004
            if np.any(lo > hi):
                raise ConfigError(f"part type {pt.name} ({2 * r * 1000:.0f} mm across) does not fit the "
                                  f"{cfg.workcell} pick area; use a larger tray_size")
            lowest = None  # piled: the lowest spot seen, taken if none stays under the cell's pile height
            for _ in range(PLACEMENT_TRIES):
                xy = rng.uniform(lo, hi)
                if not cell.holds(xy, r):
                    continue
                near = [(o, q, z) for o, q, _, z in placed if np.linalg.norm(xy - q) < r + o.footprint_radius]
                if cfg.pile:
                    bottom = max([z + o.height for o, _, z in near], default=cell.floor_z) + 0.002
                    if bottom - cell.floor_z > cell.max_pile_height:
                        lowest = (xy, bottom) if lowest is None or bottom < lowest[1] else lowest
                        continue
                    placed.append((pt, xy, float(rng.uniform(-np.pi, np.pi)), bottom))
                    break
                if all(np.linalg.norm(xy - q) >= r + o.footprint_radius + PART_GAP for o, q, _, _ in placed):
                    placed.append((pt, xy, float(rng.uniform(-np.pi, np.pi)), cell.floor_z))  # drop drawn in build
                    break
            else:
                if lowest is not None:
                    placed.append((pt, lowest[0], float(rng.uniform(-np.pi, np.pi)), lowest[1]))
                    continue
                raise ConfigError(f"{cfg.parts} parts do not fit in the {cfg.workcell} pick area "
                                  f"({2 * cell.pick_half[0]:.2f} x {2 * cell.pick_half[1]:.2f} m); use fewer parts "
                                  "or a larger tray_size")
        return placed

    def build(self, seed: int, calibration_board: str | None = None) -> None:
        """Compile the scene of this seed (parts at their drop poses, not yet settled).

        calibration_board: also add a checkerboard ("gripper": held beside the gripper, facing away from
        the tool, for eye-to-hand calibration; "table": lying in the pick area, for eye-in-hand).  It only
        adds drawn geoms, so the scene of the seed is otherwise the same."""
        rng = np.random.default_rng(seed)
        self.sensor_rng = np.random.default_rng([seed, 11])
        look_rng = np.random.default_rng([seed, 13])  # randomization draws: the layout stays the seed's
        cfg = self.config
        layout = self.sample_layout(rng)
        spec = robot.robot_spec(cfg.robot)
        draws = _add_environment(spec, cfg, look_rng)
        self.cell.build(spec)
        if cfg.randomize.surfaces:
            draws["surfaces"] = _randomize_surfaces(spec, self.cell.floor_geoms, look_rng)
        if cfg.camera_mount == "wrist":
            _add_wrist_camera(spec, cfg.fovy)
        if self.tool == "suction":
            _add_suction_needle(spec)
        jit = cfg.randomize
        cam_pos = self.cell.top_camera_position()
        angles = np.zeros(3)
        if jit.camera_mm or jit.camera_deg:
            cam_pos += look_rng.uniform(-1, 1, 3) * jit.camera_mm / 1000
            angles = look_rng.uniform(-1, 1, 3) * np.radians(jit.camera_deg)
        self.cell.add_top_camera(spec, cam_pos, yaw_jitter=angles[2], tilt=(angles[0], angles[1]))
        draws.update(camera_offset_mm=[float(x) for x in 1000 * (cam_pos - self.cell.top_camera_position())],
                     camera_angles_deg=[float(x) for x in np.degrees(angles)], sensor_seed=[int(seed), 11],
                     part_rgba=[])
        bags: list[tuple[str, str]] = []
        for i, (pt, xy, yaw, bottom) in enumerate(layout):
            look = pt.look
            spread = look.colour_jitter * (2.0 if jit.colours else 1.0)
            per_channel = jit.colours or pt.deformable  # wash bags come in many colours
            tint = rng.uniform(-spread, spread, 3) if per_channel else np.full(3, rng.uniform(-spread, spread))
            rgba = np.clip(np.array(look.rgba) + [*tint, 0.0], 0.0, 1.0)
            draws["part_rgba"].append([round(float(c), 4) for c in rgba[:3]])
            if pt.deformable:
                bags.append(_bag_xml(i, pt, rgba, np.array([xy[0], xy[1], bottom + pt.height / 2]), yaw))
            else:
                _add_part(spec, i, pt, rgba)
        clutter = [_add_clutter(spec, i, rng) for i in range(cfg.clutter)]
        if calibration_board is not None:
            from sim.calibration_board import add_board

            add_board(spec, calibration_board, np.array([*self.cell.pick_centre, self.cell.floor_z]))
        self.close()
        self.model = _compile_with_bags(spec, bags) if bags else robot.compile_spec(spec)
        self.data = mujoco.MjData(self.model)
        m, d = self.model, self.data
        self.parts = []
        top = max([z + pt.height for pt, _, _, z in layout], default=self.cell.floor_z)
        for i, (pt, xy, yaw, bottom) in enumerate(layout):
            if not cfg.pile:
                bottom += float(rng.uniform(0.002, 0.01))  # drop height
            if pt.deformable:
                flex = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_FLEX, f"part{i}_b")
                nodes = tuple(int(b) for b in m.flex_nodebodyid[m.flex_nodeadr[flex]:
                                                                 m.flex_nodeadr[flex] + m.flex_nodenum[flex]])
                self.parts.append(PartInstance(i, pt, nodes[0], (), flex, nodes))
                continue
            body = m.body(f"part{i}")
            geoms = tuple(range(body.geomadr[0], body.geomadr[0] + body.geomnum[0]))
            self.parts.append(PartInstance(i, pt, body.id, geoms))
            self._set_free_pose(body.id, *rest_pose(pt, xy, yaw, bottom))
        self.clutter_body_ids = []
        for i, (_, radius) in enumerate(clutter):
            body = m.body(f"clutter{i}")
            self.clutter_body_ids.append(body.id)
            half = np.maximum(self.cell.pick_half - radius, 0.005)
            xy = self.cell.pick_centre + rng.uniform(-half, half)
            self._set_free_pose(body.id, np.array([*xy, top + 0.01 + 0.006 * i]), _yaw_quat(rng.uniform(-np.pi, np.pi)))
        self.arm_qadr = np.array([m.joint(j).qposadr[0] for j in robot.ARM_JOINTS])
        self.arm_dofadr = np.array([m.joint(j).dofadr[0] for j in robot.ARM_JOINTS])
        self.arm_actuators = np.array([m.actuator(a).id for a in robot.ARM_ACTUATORS])
        self.gripper_actuator = m.actuator(robot.GRIPPER_ACTUATOR).id
        self.start_qpos = self._start_qpos()
        d.qpos[self.arm_qadr] = self.start_qpos
        d.ctrl[self.arm_actuators] = self.start_qpos
        d.ctrl[self.gripper_actuator] = robot.GRIPPER_STROKE
        mujoco.mj_forward(m, d)
        self.seed = seed
        self.draws = draws

    def _start_qpos(self) -> np.ndarray:
        """The arm's start pose: the one handed to the constructor, else home (the UR5e's keyframe) where
        the config starts there.  Any other start is solved by IK in controllers (make_scene)."""
        if self.given_start_qpos is not None:
            return self.given_start_qpos.copy()
        if self.config.robot == "ur5e" and start_tcp(self.config, self.cell) is None:
            return robot.HOME_QPOS.copy()
        raise ConfigError(f"the arm's start pose of this config (robot={self.config.robot}, camera_mount="
                          f"{self.config.camera_mount}, {self.config.workcell} cell) is solved by IK: build the scene "
                          "with controllers.start_pose.make_scene(config)")

    def _set_free_pose(self, body_id: int, pos: np.ndarray, quat: np.ndarray) -> None:
        m, d = self.model, self.data
        adr = m.jnt_qposadr[m.body_jntadr[body_id]]
        d.qpos[adr:adr + 3], d.qpos[adr + 3:adr + 7] = pos, quat
        dof = m.body_dofadr[body_id]
        d.qvel[dof:dof + 6] = 0.0

    def place_part(self, index: int, xy, yaw: float, drop: float = 0.002) -> None:
        """Put part `index` resting at pick-area position xy (world m), long axis at `yaw` rad (then settle)."""
        part = self.parts[index]
        self._set_free_pose(part.body_id, *rest_pose(part.type, np.asarray(xy, float), yaw, self.cell.floor_z + drop))
        mujoco.mj_forward(self.model, self.data)

    def settle(self, lin_tol: float = 0.002, ang_tol: float = 0.05, still_steps: int = 50) -> float:
        """Step until every part and occluder has moved with its support surface for `still_steps` steps
        (or settle_s passed): at rest on a still surface, at belt speed on a running belt.

        Returns the settling time, seconds."""
        m, d = self.model, self.data
        bodies = [p.body_id for p in self.parts if not p.deformable] + self.clutter_body_ids
        dofs = np.array([np.arange(m.body_dofadr[b], m.body_dofadr[b] + 6) for b in bodies], dtype=int).reshape(-1, 6)
        nodes = [b for p in self.parts for b in p.node_body_ids]
        node_dofs = np.array([np.arange(m.body_dofadr[b], m.body_dofadr[b] + 3) for b in nodes],
                             dtype=int).reshape(-1, 3)
        lin, ang = np.concatenate([dofs[:, :3], node_dofs]).reshape(-1, 3), dofs[:, 3:]
        v_surface = self.cell.surface_velocity()
        if lin.size and self.config.fault.settle_blows_up(self.seed or 0):
            d.qvel[lin[0]] = np.inf  # fault injection (tests): the next step's state is non-finite
        t0, still = d.time, 0
        while d.time - t0 < self.config.settle_s:
            step_physics(m, d, 1, "settling")
            check_simulation(m, d, "settling")
            moving = np.abs(d.qvel[lin] - v_surface).max() > lin_tol or \
                (ang.size and np.abs(d.qvel[ang]).max() > ang_tol)
            still = 0 if moving else still + 1
            if still >= still_steps:
                break
        return d.time - t0

    def reset(self, seed: int) -> None:
        """Build the scene of this seed and let the parts settle."""
        self.build(seed)
        self.settle()

    def reset_drawing_again(self, draw_seed, on_redraw) -> tuple[int, int]:
        """reset(draw_seed(0)); where settling blows up (SimulationInvalid), on_redraw(seed, error) and
        reset(draw_seed(1)), ... at most SETTLE_REDRAWS more times, then SimulationInvalid.  A blown-up scene
        is never used, and never replaced silently.  Returns (the scene seed used, redraws)."""
        for redraw in range(SETTLE_REDRAWS + 1):
            seed = draw_seed(redraw)
            try:
                self.reset(seed)
                return seed, redraw
            except SimulationInvalid as e:
                if redraw == SETTLE_REDRAWS:
                    raise SimulationInvalid(f"{e} in {SETTLE_REDRAWS + 1} scene draws (a smaller --set timestep "
                                            "avoids it)") from None
                on_redraw(seed, e)
        raise AssertionError("unreachable")

    # ---- state ---------------------------------------------------------------------
    def snapshot(self) -> tuple[np.ndarray, dict]:
        """The simulation's integration state (MuJoCo's mjSTATE_INTEGRATION: time, qpos, qvel, act, ctrl,
        ...) and the sensor's random state: what restore() needs to go back here after looking ahead."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        return state, self.sensor_rng.bit_generator.state

    def restore(self, snapshot: tuple[np.ndarray, dict]) -> None:
        """Back to a snapshot(): the same simulation state and the same sensor noise to come."""
        state, sensor_state = snapshot
        mujoco.mj_setState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)
        self.sensor_rng.bit_generator.state = sensor_state

    def flex_vertices(self, part: PartInstance) -> np.ndarray:
        """(V, 3) world positions of a deformable part's vertices."""
        m = self.model
        a = m.flex_vertadr[part.flex_id]
        return self.data.flexvert_xpos[a:a + m.flex_vertnum[part.flex_id]].copy()

    def part_pose(self, part: PartInstance) -> np.ndarray:
        """T_world_part (4, 4) of a part (a deformable part: at its vertex centroid, axes of the world)."""
        T = np.eye(4)
        if part.deformable:
            T[:3, 3] = self.flex_vertices(part).mean(axis=0)
            return T
        T[:3, :3] = self.data.xmat[part.body_id].reshape(3, 3)
        T[:3, 3] = self.data.xpos[part.body_id]
        return T

    def part_point(self, part: PartInstance) -> np.ndarray:
        """(3,) world position of the part's grasp point."""
        T = self.part_pose(part)
        return T[:3, :3] @ np.asarray(part.type.grasp_point) + T[:3, 3]

    def in_pick_area(self, part: PartInstance) -> bool:
        return self.cell.in_pick_area(self.part_point(part))

    # ---- rendering -------------------------------------------------------------------
    @property
    def renderer(self):
        if self._renderer is None:
            from sim.render import SceneRenderer

            self._renderer = SceneRenderer(self)
        return self._renderer

    def observe(self, camera: str | None = None):
        """Render a Frame (RGB, depth, instance segmentation, K, pose) from a camera (default: the scene's)."""
        return self.renderer.frame(camera or self.camera)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
