"""A seeded scene: the arm, a workcell, parts and occluders, built with mujoco.MjSpec.

World frame: z up, the table top at z = 0, the robot base at the origin.  `reset(seed)`
draws everything from the seed (layout, colours, light, camera jitter), compiles, drops
and settles the parts.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from binpick.sim import robot, spec_build
from binpick.sim.cells import make_workcell
from binpick.sim.cells.base import TOP_CAMERA
from binpick.sim.config import SceneConfig
from binpick.sim.errors import ConfigError, SimulationInvalid
from binpick.sim.layout import sample_layout
from binpick.sim.parts import PartType
from binpick.sim.physics import check_simulation, step_physics
from binpick.sim.poses import tool_down_pose
from binpick.sim.spec_build import WRIST_CAMERA, WRIST_CAMERA_POS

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
        self.tool = config.tool
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None
        self.parts: list[PartInstance] = []
        self.clutter_body_ids: list[int] = []
        self.seed: int | None = None
        self.draws: dict = {}  # every randomized draw of the last build (light, camera jitter, colours, sensor seed)
        self.start_qpos = robot.HOME_QPOS.copy()
        self._renderer = None

    # ---- building -------------------------------------------------------------------
    def build(self, seed: int, calibration_board: str | None = None) -> None:
        """Compile the scene of this seed (parts at their drop poses, not yet settled).

        calibration_board: also add a checkerboard ("gripper": held beside the gripper, facing away from
        the tool, for eye-to-hand calibration; "table": lying in the pick area, for eye-in-hand).  It only
        adds drawn geoms, so the scene of the seed is otherwise the same."""
        rng = np.random.default_rng(seed)
        self.sensor_rng = np.random.default_rng([seed, 11])
        look_rng = np.random.default_rng([seed, 13])  # randomization draws: the layout stays the seed's
        cfg = self.config
        layout = sample_layout(cfg, self.cell, rng)
        spec = robot.robot_spec(cfg.robot)
        draws = spec_build.add_environment(spec, cfg, look_rng)
        self.cell.build(spec)
        if cfg.randomize.surfaces:
            draws["surfaces"] = spec_build.randomize_surfaces(spec, self.cell.floor_geoms, look_rng)
        if cfg.camera_mount == "wrist":
            spec_build.add_wrist_camera(spec, cfg.fovy)
        if self.tool == "suction":
            spec_build.add_suction_needle(spec)
        draws.update(spec_build.add_top_camera(spec, self.cell, cfg.randomize, look_rng), sensor_seed=[int(seed), 11])
        bags, draws["part_rgba"] = spec_build.add_parts(spec, layout, rng, cfg.randomize.colours,
                                                        occluders=cfg.occlusion > 0,
                                                        rolling_friction=self.cell.rolling_friction)
        clutter = [spec_build.add_clutter(spec, i, rng) for i in range(cfg.clutter)]
        if calibration_board is not None:
            from binpick.sim.calibration_board import add_board

            add_board(spec, calibration_board, np.array([*self.cell.pick_centre, self.cell.floor_z]))
        self.close()
        self.model = spec_build.compile_with_bags(spec, bags) if bags else robot.compile_spec(spec)
        self.data = mujoco.MjData(self.model)
        self._place(layout, clutter, rng)
        self._start_arm()
        self.seed = seed
        self.draws = draws

    def _place(self, layout, clutter: list[tuple[str, float]], rng: np.random.Generator) -> None:
        """Index the compiled parts and occluders and put them at their drop poses (occluders above the parts)."""
        cfg, m = self.config, self.model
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
            occluder = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, spec_build.occluder_name(i))
            geoms = tuple(g for g in range(body.geomadr[0], body.geomadr[0] + body.geomnum[0]) if g != occluder)
            self.parts.append(PartInstance(i, pt, body.id, geoms))
            pose = spec_build.poured_pose(pt, xy, bottom, rng) if self.cell.pours else \
                spec_build.rest_pose(pt, xy, yaw, bottom)
            self._set_free_pose(body.id, *pose)
        self.clutter_body_ids = []
        for i, (_, radius) in enumerate(clutter):
            body = m.body(f"clutter{i}")
            self.clutter_body_ids.append(body.id)
            half = np.maximum(self.cell.pick_half - radius, 0.005)
            xy = self.cell.pick_centre + rng.uniform(-half, half)
            self._set_free_pose(body.id, np.array([*xy, top + 0.01 + 0.006 * i]),
                                spec_build.yaw_quat(rng.uniform(-np.pi, np.pi)))

    def _start_arm(self) -> None:
        """The arm's joint and actuator handles, and the arm at its start pose, gripper open."""
        m, d = self.model, self.data
        self.arm_qadr = np.array([m.joint(j).qposadr[0] for j in robot.ARM_JOINTS])
        self.arm_dofadr = np.array([m.joint(j).dofadr[0] for j in robot.ARM_JOINTS])
        self.arm_actuators = np.array([m.actuator(a).id for a in robot.ARM_ACTUATORS])
        self.gripper_actuator = m.actuator(robot.GRIPPER_ACTUATOR).id
        self.start_qpos = self._start_qpos()
        d.qpos[self.arm_qadr] = self.start_qpos
        d.ctrl[self.arm_actuators] = self.start_qpos
        d.ctrl[self.gripper_actuator] = robot.GRIPPER_STROKE
        mujoco.mj_forward(m, d)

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
        self._set_free_pose(part.body_id, *spec_build.rest_pose(part.type, np.asarray(xy, float), yaw,
                                                                self.cell.floor_z + drop))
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
        """Build the scene of this seed, let the parts settle and, with config.occlusion, hide that share of
        each part from the scene's camera (draws["occlusion"])."""
        self.build(seed)
        self.settle()
        if self.config.occlusion:
            from binpick.sim.occlusion import place_occluders

            self.draws["occlusion"] = place_occluders(self, self.config.occlusion, np.random.default_rng([seed, 19]))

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
            from binpick.sim.render import SceneRenderer

            self._renderer = SceneRenderer(self)
        return self._renderer

    def observe(self, camera: str | None = None):
        """Render a Frame (RGB, depth, instance segmentation, K, pose) from a camera (default: the scene's)."""
        return self.renderer.frame(camera or self.camera)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
