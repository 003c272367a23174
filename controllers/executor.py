"""Grasp execution as a state machine on the simulated arm: one phase sequence for every tool.

PREGRASP (above the part) -> APPROACH (down the tool axis) -> CLOSE -> LIFT -> HOLD (1 s)
-> TRANSPORT (over the place target of the workcell) -> PLACE (down, release, up) -> RETREAT
(home).  Each phase is a method of the tool's attempt (_FingerAttempt, _SuctionAttempt) and delegates to
motion.py (plans, moves, tracking), checks.py (collisions, contacts, heights, workspace) and the tool's
module (tools/fingers.py, tools/suction.py: close, hold, release).  On a still surface every Cartesian
segment is a straight line of IK waypoints (mink, robot-only model) played back with a minimum-jerk time
law through the arm's position servos.  On a running belt the part's pose is predicted from the belt speed
and the time the arm needs to get there (interception, S3), and PREGRASP to LIFT follow the moving part:
the commanded pose blends from the start to the moving goal with a minimum-jerk weight, IK is solved each
control step, and the servo lag is fed forward.  Each phase has a timeout; contacts of the robot with the
workcell (other than fingertips on its floors) end the attempt as COLLISION.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from controllers.checks import ContactMap, Heights, check_closed, check_reach
from controllers.ik import ArmIK
from controllers.judge import RISE_M, Attempt, Failure, Outcome, Phase, judge_lift
from controllers.motion import Motion, limit_tilt
from controllers.tools.fingers import Fingers
from controllers.tools.suction import (
    SUCTION_NORMAL_APPROACH_M,
    SUCTION_PRESS_M,
    SUCTION_RELEASE_S,
    SUCTION_SETTLE_S,
    Suction,
)
from detector.candidates import GraspPose
from sim import robot
from sim.errors import SimulationInvalid
from sim.poses import tool_down_pose
from sim.scene import Scene, check_simulation

PHASES = (Phase.PREGRASP, Phase.APPROACH, Phase.CLOSE, Phase.LIFT, Phase.HOLD, Phase.TRANSPORT, Phase.PLACE,
          Phase.RETREAT)
HOME_CLEARANCE_Z_M = 0.15  # go_home lifts a tool lower than this ...
HOME_LIFT_Z_M = 0.2  # ... to this height before it heads home


@dataclass(frozen=True, kw_only=True)
class ExecutorConfig:
    """Distances in m, speeds in m/s, times in s.

    pregrasp_height: start of the approach above the grasp.  lift_height: lift above the grasp
    (success needs >= RISE_M).  hold_s: hold time after lifting.  speed / approach_speed: TCP
    speed in free space / near the part.  close_s: time to close.  opening_margin: jaw
    opening beyond the part width on each side.  control_dt: servo update period.
    waypoint_step: spacing of IK waypoints.  settle_tol: joint error (rad) that ends a move.
    move_timeout_s: longest wait for the arm to settle after a move.  phase_timeout_s: longest
    simulated time of any one phase (TIMEOUT beyond it).
    """

    pregrasp_height: float = 0.08
    lift_height: float = 0.12
    hold_s: float = 1.0
    speed: float = 0.6
    approach_speed: float = 0.15
    close_s: float = 0.35
    finger_speed: float = 0.1
    opening_margin: float = robot.JAW_MARGIN_M
    control_dt: float = 0.01
    waypoint_step: float = 0.02
    settle_tol: float = 0.01
    move_timeout_s: float = 1.0
    transport_height: float = 0.22
    phase_timeout_s: float = 6.0
    retreat: bool = True

    def __post_init__(self) -> None:
        if self.lift_height < RISE_M:
            raise ValueError(f"lift_height must be >= {RISE_M} m (the success definition), got {self.lift_height}")
        if min(self.pregrasp_height, self.hold_s, self.speed, self.approach_speed, self.close_s,
               self.control_dt, self.waypoint_step) <= 0:
            raise ValueError("ExecutorConfig heights, speeds and times must be positive")


class GraspExecutor:
    """Runs GraspPoses on one compiled Scene (make a new executor after Scene.reset) and reports Attempts."""

    def __init__(self, scene: Scene, ik: ArmIK | None = None, config: ExecutorConfig = ExecutorConfig()) -> None:
        self.scene = scene
        self.ik = ik or ArmIK(robot=scene.config.robot)
        self.config = config
        self.model = scene.model
        self.on_step = None  # called after every control step (a video recorder)
        self.contacts = ContactMap(scene)
        self.motion = Motion(scene, self.ik, config, self.step)
        self.fingers = Fingers(self.motion, self.contacts, config.close_s)
        self.suction = Suction(self.motion) if scene.tool == "suction" else None
        self.n_sub = max(1, int(round(config.control_dt / scene.model.opt.timestep)))
        self.phase_time: dict[str, float] = {}  # simulated s per phase of the attempt running
        self.watch = None  # called every control step while a part is held (raises Failure when it is not)

    def step(self, phase: Phase) -> None:
        """One control period of physics, then the checks: a blow-up, a collision, the phase's timeout,
        the hold being watched."""
        m, d = self.scene.model, self.scene.data
        for _ in range(self.n_sub):
            mujoco.mj_step(m, d)
        try:
            check_simulation(m, d, f"in {phase.value}")
        except SimulationInvalid as e:
            raise Failure(Outcome.SIM_INVALID, str(e)) from None
        self.contacts.check_collision()
        spent = self.phase_time.get(phase.value, 0.0) + self.n_sub * m.opt.timestep
        self.phase_time[phase.value] = spent
        if spent > self.config.phase_timeout_s:
            raise Failure(Outcome.TIMEOUT, f"{phase.value} ran past {self.config.phase_timeout_s:.1f} s")
        if self.watch is not None:
            self.watch()
        if self.on_step is not None:
            self.on_step()

    def execute(self, grasp: GraspPose, target_instance: int | None, surface_velocity=None,
                t_observed: float | None = None, place_class: str | None = None) -> Attempt:
        """Run one attempt through PHASES.  target_instance: the part the proposer meant (for WRONG_PART).
        place_class: the class the proposer named, which picks the place target (sorting cells; never the
        held part's true class).

        surface_velocity: (3,) m/s of the surface the part rides on (a belt's speed, known to the
        cell controller); with t_observed (s, the frame's time) the grasp is intercepted."""
        self._check_model()
        self.phase_time, self.watch, self.motion.q_cmd = {}, None, None
        attempt = Attempt(Outcome.SUCCESS, "", Phase.PREGRASP, target_instance)
        kind = _SuctionAttempt if grasp.tool == "suction" else _FingerAttempt
        run = kind(self, grasp, attempt, place_class, surface_velocity, t_observed)
        try:
            for phase in PHASES:
                run.phase = phase
                getattr(run, phase.name.lower())()
                if run.done:
                    break
        except Failure as abort:
            attempt.outcome, attempt.reason = abort.outcome, abort.reason
        if self.suction is not None:
            self.suction.release()  # the model as it was before the attempt
        self.watch = None
        attempt.phase = run.phase
        attempt.phase_s = dict(self.phase_time)
        return attempt

    def go_home(self) -> None:
        """Open the gripper and drive the arm back to the home pose (after any attempt)."""
        self._check_model()
        self.phase_time, self.watch, self.motion.q_cmd = {}, None, None
        motion = self.motion
        try:
            motion.fingers(Phase.RETREAT, robot.GRIPPER_STROKE, 0.2)
            T_now = motion.tcp_pose()
            if T_now[2, 3] < HOME_CLEARANCE_Z_M:
                T_up = T_now.copy()
                T_up[2, 3] = HOME_LIFT_Z_M
                motion.move(Phase.RETREAT, T_up, self.config.approach_speed, require_reach=False)
            motion.move(Phase.RETREAT, self.ik.fk(self.scene.start_qpos), self.config.speed, require_reach=False)
        except Failure:  # no collision-free path home: put the arm there (documented reset)
            d = self.scene.data
            d.qpos[self.scene.arm_qadr] = self.scene.start_qpos
            d.qvel[self.scene.arm_dofadr] = 0.0
            d.ctrl[self.scene.arm_actuators] = self.scene.start_qpos
            mujoco.mj_forward(self.scene.model, d)

    def _check_model(self) -> None:
        if self.scene.model is not self.model:
            raise RuntimeError("the scene was rebuilt (Scene.reset) since this GraspExecutor was made: make a new one")


class _Attempt:
    """One attempt's phases; `phase` is the one running, `done` ends the sequence early."""

    def __init__(self, ex: GraspExecutor, grasp: GraspPose, attempt: Attempt, place_class: str | None) -> None:
        self.ex, self.grasp, self.attempt, self.place_class = ex, grasp, attempt, place_class
        self.cfg, self.scene, self.motion = ex.config, ex.scene, ex.motion
        self.cell = ex.scene.cell
        self.heights = Heights(ex.scene)
        self.phase = Phase.PREGRASP
        self.done = False


class _FingerAttempt(_Attempt):
    """The two-finger gripper; on a running belt PREGRASP runs the whole interception up to LIFT (its failures
    are reported as PREGRASP's)."""

    def __init__(self, ex, grasp, attempt, place_class, surface_velocity, t_observed) -> None:
        super().__init__(ex, grasp, attempt, place_class)
        self.fingers = ex.fingers
        self.v = np.zeros(3) if surface_velocity is None else np.asarray(surface_velocity, dtype=float)
        self.moving = bool(np.linalg.norm(self.v) > 1e-6)
        self.t_obs = float(ex.scene.data.time if t_observed is None else t_observed)
        self.T_grasp = self.T_pre = self.T_lift = self.T_over = None
        self.opening = 0.0
        self.held = None
        self.target = None
        self.intercepted = False

    def pregrasp(self) -> None:
        cfg, motion = self.cfg, self.motion
        self.T_grasp = motion.equivalent_grasp(self.grasp.T_world_grasp)
        check_reach(self.T_grasp[:3, 3])
        self.opening = min(robot.GRIPPER_STROKE, self.grasp.width_m + 2 * cfg.opening_margin)
        self.T_pre = self.T_grasp.copy()
        self.T_pre[:3, 3] += self.T_grasp[:3, 2] * -cfg.pregrasp_height
        self.scene.data.ctrl[self.scene.gripper_actuator] = self.opening
        self.T_lift = self.T_grasp.copy()
        self.T_lift[2, 3] += cfg.lift_height
        if self.moving:
            self.T_lift = self._intercept()
            self.intercepted = True
        else:
            motion.move(self.phase, self.T_pre, cfg.speed)

    def approach(self) -> None:
        if not self.intercepted:
            self.motion.move(self.phase, self.T_grasp, self.cfg.approach_speed, require_reach=False)

    def close(self) -> None:
        if not self.intercepted:
            self.attempt.grip_width_m = self.fingers.close(self.phase)
            check_closed(self.attempt.grip_width_m)

    def lift(self) -> None:
        if not self.intercepted:
            self.motion.move(self.phase, self.T_lift, self.cfg.approach_speed * 2, require_reach=False)
        self.attempt.grip_width_m = self.motion.grip_width()
        lifted = self.fingers.lifted(self.heights)
        self.attempt.lifted_instances = lifted
        judge_lift(lifted, self.attempt.target_instance, self.heights.occluders_lifted())
        self.held = self.scene.parts[lifted[0]]

    def hold(self) -> None:
        held, phase = self.held, self.phase
        self.fingers.hold(held)
        self.ex.watch = lambda: self.fingers.check_held(held, phase)
        self.motion.wait(phase, self.cfg.hold_s)

    def transport(self) -> None:
        held, cfg = self.held, self.cfg
        self.ex.watch = lambda: self.fingers.check_held(held, Phase.TRANSPORT)
        self.target = self.cell.place_target(self.scene, held, self.place_class)
        T_lift, target = self.T_lift, self.target
        yaw = float(np.arctan2(T_lift[1, 0], T_lift[0, 0])) if target.yaw is None else target.yaw
        self.T_over = self.motion.equivalent_grasp(tool_down_pose(np.array([*target.xy, cfg.transport_height]), yaw))
        self.motion.move(self.phase, self.T_over, cfg.speed, require_reach=target.yaw is not None)

    def place(self) -> None:
        held, cfg, motion = self.held, self.cfg, self.motion
        if self.target.release_z < cfg.transport_height - 1e-3:
            self.ex.watch = lambda: self.fingers.check_held(held, Phase.PLACE)
            T_release = self.T_over.copy()
            T_release[2, 3] = self.target.release_z
            motion.move(self.phase, T_release, cfg.approach_speed, require_reach=False)
        self.ex.watch = None
        self.fingers.release(self.phase, self.opening)
        motion.move(self.phase, self.T_over, cfg.approach_speed * 2, require_reach=False)
        failure = self.cell.judge_place(self.scene, held)
        if failure:
            raise Failure(Outcome.PLACE_FAIL, failure)
        self.attempt.reason = "lifted, held and placed"
        if not cfg.retreat:
            self.done = True

    def retreat(self) -> None:
        self.motion.move(self.phase, self.ex.ik.fk(self.scene.start_qpos), self.cfg.speed, require_reach=False)

    def _intercept(self) -> np.ndarray:
        """PREGRASP to LIFT on a part riding at velocity v (m/s), its grasp observed at t_obs.
        Returns the lift pose reached."""
        d, cfg, motion, v, t_obs = self.scene.data, self.cfg, self.motion, self.v, self.t_obs

        def moving(T: np.ndarray):
            def at(t: float) -> np.ndarray:
                out = T.copy()
                out[:3, 3] += v * (t - t_obs)
                return out
            return at

        pre_at, grasp_at = moving(self.T_pre), moving(self.T_grasp)
        T_now = motion.tcp_pose()
        duration = 0.5
        for _ in range(3):  # fixed point: time to reach where the part will be when the arm gets there
            T_goal = pre_at(d.time + duration)
            check_reach(T_goal[:3, 3])
            res = self.ex.ik.solve(T_goal, motion.q_arm, q_posture=motion.q_arm)
            if not res.converged:
                raise Failure(Outcome.IK_FAIL, "no IK solution at the interception point")
            dist = float(np.linalg.norm(T_goal[:3, 3] - T_now[:3, 3]))
            duration = motion.duration(dist, cfg.speed, float(np.abs(res.q - motion.q_arm).max()), shortest=0.3)
        check_reach(grasp_at(d.time + duration + 1.0)[:3, 3])
        motion.track(Phase.PREGRASP, lambda t: T_now, pre_at, duration)
        motion.track(Phase.APPROACH, pre_at, grasp_at, motion.duration(cfg.pregrasp_height, cfg.approach_speed, 0.0,
                                                                      shortest=0.3))
        motion.track(Phase.CLOSE, grasp_at, grasp_at, cfg.close_s, grip_to=robot.GRIPPER_CLOSED_CTRL)
        self.attempt.grip_width_m = self.motion.grip_width()
        check_closed(self.attempt.grip_width_m)
        T_lift = grasp_at(d.time + 0.3)
        T_lift[2, 3] += cfg.lift_height
        motion.track(Phase.LIFT, grasp_at, lambda t: T_lift,
                     motion.duration(cfg.lift_height, 2 * cfg.approach_speed, 0.0, shortest=0.4))
        motion.q_cmd = None
        return T_lift


class _SuctionAttempt(_Attempt):
    """The needle gripper on a soft bag: lifted out along the workcell's extraction path, no retreat."""

    def __init__(self, ex, grasp, attempt, place_class, surface_velocity, t_observed) -> None:
        super().__init__(ex, grasp, attempt, place_class)
        self.suction = ex.suction
        self.T_tip = self.T_pre = self.T_over = None
        self.yaw = 0.0
        self.held = None
        self.held_index: int | None = None
        self.high = 0.0
        self.target = None

    def pregrasp(self) -> None:
        cfg, cell, suction = self.cfg, self.cell, self.suction
        self.T_tip = limit_tilt(self.grasp.T_world_grasp, np.radians(cell.max_tool_tilt_deg))
        check_reach(self.T_tip[:3, 3])
        self.scene.data.ctrl[self.scene.gripper_actuator] = robot.GRIPPER_CLOSED_CTRL  # fingers out of the way
        # Straight down from above the point, then the last few centimetres along the surface normal.
        T_tip = self.T_tip
        self.T_pre = T_tip.copy()
        self.T_pre[:3, 3] -= T_tip[:3, 2] * SUCTION_NORMAL_APPROACH_M
        T_above = self.T_pre.copy()
        T_above[2, 3] = max(self.T_pre[2, 3], cell.approach_clearance_z, T_tip[2, 3] + cfg.pregrasp_height)
        self.motion.move(self.phase, suction.tcp_for_tip(T_above), cfg.speed)

    def approach(self) -> None:
        cfg, motion, suction = self.cfg, self.motion, self.suction
        motion.move(self.phase, suction.tcp_for_tip(self.T_pre), cfg.approach_speed)
        T_press = self.T_tip.copy()
        T_press[:3, 3] += self.T_tip[:3, 2] * SUCTION_PRESS_M
        motion.move(self.phase, suction.tcp_for_tip(T_press), cfg.approach_speed, require_reach=False)

    def close(self) -> None:
        self.held_index = self.suction.close()
        self.motion.wait(self.phase, SUCTION_SETTLE_S)

    def lift(self) -> None:
        cfg, cell, motion, suction, scene = self.cfg, self.cell, self.motion, self.suction, self.scene
        self.ex.watch = lambda: suction.check_held(Phase.LIFT)
        T = motion.tcp_pose()
        self.yaw = float(np.arctan2(T[1, 0], T[0, 0]))
        for waypoint in cell.extraction(suction.tip()):
            motion.move(self.phase, suction.tcp_for_tip(tool_down_pose(waypoint, self.yaw)), cfg.approach_speed * 2,
                        require_reach=False)
        lifted = [p.index for p in scene.parts if self.heights.risen(p)]
        self.attempt.lifted_instances = lifted
        held_index = self.held_index
        if held_index not in lifted:
            raise Failure(Outcome.SLIP, "the bag did not come up with the needle")
        judge_lift([held_index] + [i for i in lifted if i != held_index and cell.extracted(scene, scene.parts[i])],
                   self.attempt.target_instance)
        self.held = scene.parts[held_index]
        if not cell.extracted(scene, self.held):
            low = float(scene.flex_vertices(self.held)[:, 2].min())
            raise Failure(Outcome.SLIP, f"the bag caught on the way out (lowest point {low * 1000:.0f} mm, "
                                        f"needle tip {suction.tip()[2] * 1000:.0f} mm)")

    def hold(self) -> None:
        self.ex.watch = lambda: self.suction.check_held(Phase.HOLD)
        self.motion.wait(self.phase, self.cfg.hold_s)

    def transport(self) -> None:
        cfg = self.cfg
        self.ex.watch = lambda: self.suction.check_held(Phase.TRANSPORT)
        self.target = self.cell.place_target(self.scene, self.held, self.place_class)
        self.high = max(cfg.transport_height, self.cell.transport_height)
        self.T_over = tool_down_pose(np.array([*self.target.xy, self.high]), self.yaw)
        self.motion.move(self.phase, self.suction.tcp_for_tip(self.T_over), cfg.speed, require_reach=False)

    def place(self) -> None:
        T_release = self.T_over.copy()
        T_release[2, 3] = min(self.target.release_z, self.high)
        self.motion.move(self.phase, self.suction.tcp_for_tip(T_release), self.cfg.approach_speed * 2,
                         require_reach=False)
        self.ex.watch = None
        self.suction.release()
        self.motion.wait(self.phase, SUCTION_RELEASE_S)
        failure = self.cell.judge_place(self.scene, self.held)
        if failure:
            raise Failure(Outcome.PLACE_FAIL, failure)
        self.attempt.reason = "lifted out, held and placed"
        self.done = True  # the needle gripper's attempt ends over the place target
