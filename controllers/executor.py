"""Grasp execution as a state machine on the simulated arm: one phase sequence for every tool.

PREGRASP (above the part) -> APPROACH (down the tool axis) -> CLOSE -> LIFT -> HOLD (1 s)
-> TRANSPORT (over the place target of the workcell) -> PLACE (down, release, up, the part at rest)
-> RETREAT (home; only with ExecutorConfig.retreat, since the outcome is known after PLACE).
Each phase is a method of the tool's attempt (FingerAttempt in tools/fingers.py, SuctionAttempt
in tools/suction.py) and delegates to motion.py (plans, moves, tracking), checks.py (collisions,
contacts, heights, workspace) and the tool (close, hold, release).  On a still surface every Cartesian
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

from binpick.controllers.checks import ContactMap
from binpick.controllers.ik import ArmIK
from binpick.controllers.judge import RISE_M, Attempt, Failure, Outcome, Phase
from binpick.controllers.motion import Motion
from binpick.controllers.tools.fingers import FingerAttempt, Fingers
from binpick.controllers.tools.suction import Suction, SuctionAttempt
from binpick.detector.candidates import GraspPose
from binpick.sim import robot
from binpick.sim.errors import ConfigError, SimulationInvalid
from binpick.sim.physics import check_simulation, step_physics
from binpick.sim.scene import Scene

PHASES = (Phase.PREGRASP, Phase.APPROACH, Phase.CLOSE, Phase.LIFT, Phase.HOLD, Phase.TRANSPORT, Phase.PLACE,
          Phase.RETREAT)
HOME_CLEARANCE_Z_M = 0.15  # go_home lifts a tool lower than this ...
HOME_LIFT_Z_M = 0.2  # ... to this height before it heads home


@dataclass(frozen=True, kw_only=True)
class ExecutorConfig:
    """Distances in m, speeds in m/s, times in s.

    pregrasp_height: start of the approach above the grasp.  lift_height: lift above the grasp
    (success needs >= RISE_M).  hold_s: hold time after lifting.  speed / approach_speed: highest TCP
    speed in free space / near the part (moves are timed within the arm's sim.robot.MOTION_LIMITS too).
    carry_accel: highest TCP acceleration while a part is held, m/s^2 (a held part slides in the grip
    under harder accelerations).
    close_s: time to close.  opening_margin: jaw opening beyond the part width on each side.
    control_dt: servo update period.  waypoint_step: spacing of IK waypoints.  settle_tol: joint error
    (rad) that ends a move.  move_timeout_s: longest wait for the arm to settle after a move.
    phase_timeout_s: longest simulated time of any one phase (TIMEOUT beyond it).  retreat: drive the
    arm home after a placed part (the outcome is known by then: off for trials; rounds and the gym env
    send the arm home between attempts with go_home).  place_settle_s: longest wait for a released part
    to come to rest before the place is judged.
    """

    pregrasp_height: float = 0.08
    lift_height: float = 0.12
    hold_s: float = 1.0
    speed: float = 1.0
    approach_speed: float = 0.25
    carry_accel: float = 1.2
    close_s: float = 0.35
    finger_speed: float = 0.1
    opening_margin: float = robot.JAW_MARGIN_M
    control_dt: float = 0.01
    waypoint_step: float = 0.02
    settle_tol: float = 0.01
    move_timeout_s: float = 1.0
    transport_height: float = 0.22
    phase_timeout_s: float = 6.0
    retreat: bool = False
    place_settle_s: float = 1.0

    def __post_init__(self) -> None:
        if self.lift_height < RISE_M:
            raise ConfigError(f"lift_height must be >= {RISE_M} m (the success definition), got {self.lift_height}")
        if min(self.pregrasp_height, self.hold_s, self.speed, self.approach_speed, self.carry_accel, self.close_s,
               self.control_dt, self.waypoint_step) <= 0 or self.place_settle_s < 0:
            raise ConfigError("ExecutorConfig heights, speeds, accelerations and times must be positive")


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
        m, d, name = self.scene.model, self.scene.data, phase.value
        try:
            step_physics(m, d, self.n_sub, f"in {name}")
            check_simulation(m, d, f"in {name}")
        except SimulationInvalid as e:
            raise Failure(Outcome.SIM_INVALID, str(e)) from None
        self.contacts.check_collision()
        spent = self.phase_time.get(name, 0.0) + self.n_sub * m.opt.timestep
        self.phase_time[name] = spent
        if spent > self.config.phase_timeout_s:
            raise Failure(Outcome.TIMEOUT, f"{name} ran past {self.config.phase_timeout_s:.1f} s")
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
        kind = SuctionAttempt if grasp.tool == "suction" else FingerAttempt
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
