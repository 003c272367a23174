"""Grasp execution as an explicit state machine on the simulated arm.

PREGRASP (above the part) -> APPROACH (down the tool axis) -> CLOSE -> LIFT -> HOLD (1 s)
-> TRANSPORT (over the place target of the workcell) -> PLACE (down, open, up) -> RETREAT
(home).  On a still surface every Cartesian segment is planned as a straight line of IK
waypoints (mink, robot-only model), played back with a minimum-jerk time law through the
arm's position servos.  On a running belt the part's pose is predicted from the belt speed
and the time the arm needs to get there (interception, S3), and PREGRASP to LIFT follow the
moving part: the commanded pose blends from the start to the moving goal with a
minimum-jerk weight, IK is solved each control step, and the servo lag is fed forward.
Each phase has a timeout; contacts of the robot with the workcell (other than fingertips
on its floors) end the attempt as COLLISION.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from controllers.ik import ArmIK
from controllers.judge import RISE_M, Attempt, Failure, Outcome, Phase, judge_lift
from detector.candidates import GraspPose
from sim import robot
from sim.errors import SimulationInvalid
from sim.poses import rotation_angle, tool_down_pose
from sim.scene import Scene, check_simulation

IN_HAND_TOL_M = 0.01  # a held part that shifted this far in the hand has slipped
SUCTION_REACH_M = 0.032  # the needle takes hold of a surface it touches this close to its tip
SUCTION_NODES = 4  # the bag's nodes nearest the tip that the suction holds
SUCTION_CAPACITY_N = 40.0  # the needle gripper lets go beyond this net pull on the held bag, N
SUCTION_PRESS_M = 0.004  # the needle presses this far past the detected surface
SUCTION_NORMAL_APPROACH_M = 0.04  # the last stretch of the approach runs along the surface normal


@dataclass(frozen=True, kw_only=True)
class ExecutorConfig:
    """Distances in m, speeds in m/s, times in s.

    pregrasp_height: start of the approach above the grasp.  lift_height: lift above the grasp
    (success needs >= 0.05).  hold_s: hold time after lifting.  speed / approach_speed: TCP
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
        if self.lift_height < 0.05:
            raise ValueError(f"lift_height must be >= 0.05 m (the success definition), got {self.lift_height}")
        if min(self.pregrasp_height, self.hold_s, self.speed, self.approach_speed, self.close_s,
               self.control_dt, self.waypoint_step) <= 0:
            raise ValueError("ExecutorConfig heights, speeds and times must be positive")


def _limit_tilt(T: np.ndarray, max_tilt: float) -> np.ndarray:
    """The pose with its tool z axis tilted at most `max_tilt` rad from straight down (same azimuth)."""
    z = T[:3, 2]
    tilt = float(np.arccos(np.clip(-z[2], -1.0, 1.0)))
    if tilt <= max_tilt:
        return T
    horizontal = z[:2] / max(np.linalg.norm(z[:2]), 1e-9)
    z_new = np.array([*(np.sin(max_tilt) * horizontal), -np.cos(max_tilt)])
    R = Rotation.align_vectors([z_new], [z])[0].as_matrix()  # smallest turn from z to z_new
    out = T.copy()
    out[:3, :3] = R @ T[:3, :3]
    return out


def _min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


class GraspExecutor:
    """Runs one GraspPose on a Scene and reports an Attempt."""

    def __init__(self, scene: Scene, ik: ArmIK | None = None, config: ExecutorConfig = ExecutorConfig()) -> None:
        self.scene = scene
        self.ik = ik or ArmIK(robot=scene.config.robot)
        self.config = config
        self.on_step = None  # called after every control step (a video recorder)
        self._bind()

    def _bind(self) -> None:
        m = self.scene.model
        self._model_id = id(m)
        robot_bodies = set(robot.robot_body_ids(m).tolist())
        self.robot_geom = np.array([m.geom_bodyid[g] in robot_bodies for g in range(m.ngeom)])
        finger_bodies = {m.body("left_finger").id, m.body("right_finger").id}
        self.finger_geom = np.array([m.geom_bodyid[g] in finger_bodies for g in range(m.ngeom)])
        movable = {g for p in self.scene.parts for g in p.geom_ids}
        movable |= {g for g in range(m.ngeom) if m.geom_bodyid[g] in set(self.scene.clutter_body_ids)}
        self.env_geom = np.array([(not self.robot_geom[g]) and g not in movable for g in range(m.ngeom)])
        self.floor_geom = np.zeros(m.ngeom, bool)
        for name in self.scene.cell.floor_geoms:
            self.floor_geom[m.geom(name).id] = True
        self.left_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("left_finger").id}
        self.right_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("right_finger").id}
        self.part_of_geom = np.full(m.ngeom, -1)
        for p in self.scene.parts:
            self.part_of_geom[list(p.geom_ids)] = p.index
        act = self.scene.arm_actuators
        self.lag_s = -m.actuator_biasprm[act, 2] / m.actuator_gainprm[act, 0]  # kv / kp per arm servo
        self.suction_eqs: dict[int, list[int]] = {}  # deformable part -> its suction equalities (one per node)
        self.tip_offset = 0.0
        if self.scene.tool == "suction":
            from sim.scene import SUCTION_SITE

            tip = m.site(SUCTION_SITE).id
            self.tip_offset = float(m.site_pos[tip][2] - m.site_pos[m.site(robot.TCP_SITE).id][2])
            for p in self.scene.parts:
                if p.deformable:
                    self.suction_eqs[p.index] = [e for e in range(m.neq) if m.eq_type[e] == mujoco.mjtEq.mjEQ_CONNECT
                                                 and m.eq_obj2id[e] in p.node_body_ids]
        self.pad_ids = [m.geom(n).id for n in robot.PAD_GEOMS]
        self.finger_qadr = [m.joint(j).qposadr[0] for j in robot.FINGER_JOINTS]
        self.tcp_site = m.site(robot.TCP_SITE).id
        self.n_sub = max(1, int(round(self.config.control_dt / m.opt.timestep)))

    # ---- low level -----------------------------------------------------------------
    @property
    def q_arm(self) -> np.ndarray:
        return self.scene.data.qpos[self.scene.arm_qadr].copy()

    def tcp_pose(self) -> np.ndarray:
        d = self.scene.data
        T = np.eye(4)
        T[:3, :3] = d.site_xmat[self.tcp_site].reshape(3, 3)
        T[:3, 3] = d.site_xpos[self.tcp_site]
        return T

    def grip_width(self) -> float:
        return float(sum(self.scene.data.qpos[a] for a in self.finger_qadr))

    def _check_contacts(self) -> None:
        d = self.scene.data
        if d.ncon == 0:
            return
        g = d.contact.geom[: d.ncon]
        g = g[(g >= 0).all(axis=1)]  # a flex (a soft part) has no geom: touching it is allowed
        for a, b in ((g[:, 0], g[:, 1]), (g[:, 1], g[:, 0])):
            hit = self.robot_geom[a] & self.env_geom[b] & ~(self.finger_geom[a] & self.floor_geom[b])
            if hit.any():
                k = int(np.argmax(hit))
                m = self.scene.model
                raise Failure(Outcome.COLLISION, f"{m.geom(int(a[k])).name} touched {m.geom(int(b[k])).name}")

    def _step(self, phase: Phase) -> None:
        m, d = self.scene.model, self.scene.data
        for _ in range(self.n_sub):
            mujoco.mj_step(m, d)
        try:
            check_simulation(m, d, f"in {phase.value}")
        except SimulationInvalid as e:
            raise Failure(Outcome.SIM_INVALID, str(e)) from None
        self._check_contacts()
        spent = self._phase_time.get(phase.value, 0.0) + self.n_sub * m.opt.timestep
        self._phase_time[phase.value] = spent
        if spent > self.config.phase_timeout_s:
            raise Failure(Outcome.TIMEOUT, f"{phase.value} ran past {self.config.phase_timeout_s:.1f} s")
        if self._watch is not None:
            self._watch()
        if self.on_step is not None:
            self.on_step()

    def _plan(self, T_goal: np.ndarray, q_start: np.ndarray) -> list[np.ndarray]:
        """IK waypoints along the straight line (position) and slerp (orientation) to T_goal."""
        T_start = self.ik.fk(q_start)
        dist = float(np.linalg.norm(T_goal[:3, 3] - T_start[:3, 3]))
        ang = rotation_angle(T_start[:3, :3], T_goal[:3, :3])
        n = max(2, int(np.ceil(max(dist / self.config.waypoint_step, ang / 0.15))) + 1)
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T_start[:3, :3], T_goal[:3, :3]])))
        path, q = [q_start.copy()], q_start.copy()
        for s in np.linspace(0.0, 1.0, n)[1:]:
            T = np.eye(4)
            T[:3, :3] = slerp([s]).as_matrix()[0]
            T[:3, 3] = T_start[:3, 3] + s * (T_goal[:3, 3] - T_start[:3, 3])
            res = self.ik.solve(T, q, q_posture=q)
            if not res.converged:
                raise Failure(Outcome.IK_FAIL, f"IK did not converge ({res.pos_err * 1000:.1f} mm, "
                                               f"{np.degrees(res.rot_err):.1f} deg)")
            if np.abs(res.q - q).max() > 0.5:
                raise Failure(Outcome.IK_FAIL, "IK path jumps between configurations")
            path.append(res.q)
            q = res.q
        return path

    def _move(self, phase: Phase, T_goal: np.ndarray, speed: float, require_reach: bool = True) -> None:
        path = np.array(self._plan(T_goal, self.q_arm if self._q_cmd is None else self._q_cmd))
        dist = float(np.linalg.norm(T_goal[:3, 3] - self.ik.fk(path[0])[:3, 3]))
        joint_dist = float(np.abs(np.diff(path, axis=0)).sum(axis=0).max())
        duration = max(0.2, 1.875 * dist / speed, 1.875 * joint_dist / 1.5)
        steps = max(1, int(np.ceil(duration / self.config.control_dt)))
        s_grid = np.linspace(0.0, 1.0, len(path))
        act = self.scene.arm_actuators
        for k in range(1, steps + 1):
            s = float(_min_jerk(np.array(k / steps)))
            q = np.array([np.interp(s, s_grid, path[:, j]) for j in range(6)])
            self.scene.data.ctrl[act] = q
            self._step(phase)
        self._q_cmd = path[-1]
        waited = 0.0
        while np.abs(self.q_arm - path[-1]).max() > self.config.settle_tol:
            if waited >= self.config.move_timeout_s:
                if require_reach:
                    raise Failure(Outcome.TIMEOUT, f"{phase.value}: arm did not reach its target in time")
                break
            self._step(phase)
            waited += self.config.control_dt

    def _gripper(self, phase: Phase, opening: float, duration: float) -> None:
        """Ramp the commanded opening to `opening` at the finger speed, then hold it."""
        d, act = self.scene.data, self.scene.gripper_actuator
        start = float(d.ctrl[act])
        ramp = max(1, int(np.ceil(abs(opening - start) / self.config.finger_speed / self.config.control_dt)))
        for k in range(1, max(ramp, int(round(duration / self.config.control_dt))) + 1):
            d.ctrl[act] = start + (opening - start) * min(1.0, k / ramp)
            self._step(phase)

    # ---- state machine ---------------------------------------------------------------
    def _pinched(self) -> set[int]:
        """Instances touched by both fingers now."""
        d = self.scene.data
        left, right = set(), set()
        for c in d.contact[: d.ncon]:
            for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if a < 0 or b < 0:
                    continue
                inst = self.part_of_geom[b]
                if inst >= 0:
                    if a in self.left_geoms:
                        left.add(int(inst))
                    elif a in self.right_geoms:
                        right.add(int(inst))
        return left & right

    def _risen(self, part) -> bool:
        return self.scene.part_pose(part)[2, 3] >= self._z0[part.index] + RISE_M

    def _occluders_lifted(self) -> int:
        """Occluders (labels, cables) risen RISE_M with the gripper."""
        d = self.scene.data
        return sum(float(d.xpos[b][2]) >= self._z0_clutter[b] + RISE_M for b in self.scene.clutter_body_ids)

    def _lifted(self) -> list[int]:
        pinched = self._pinched()
        return [p.index for p in self.scene.parts if self._risen(p) and p.index in pinched]

    # ---- suction (S2's needle gripper on soft bags) ------------------------------------------
    def _tcp_for_tip(self, T_tip: np.ndarray) -> np.ndarray:
        """TCP (fingertip) pose that puts the needle tip at T_tip (tool z along the needle)."""
        T = T_tip.copy()
        T[:3, 3] -= T_tip[:3, 2] * self.tip_offset
        return T

    def _tip(self) -> np.ndarray:
        T = self.tcp_pose()
        return T[:3, 3] + T[:3, 2] * self.tip_offset

    def _suck(self) -> int:
        """Hold the soft part whose surface touches the needle tip: connect its top nodes to the gripper."""
        m, d = self.scene.model, self.scene.data
        tip = self._tip()
        needle = m.geom("needle").id
        by_flex = {p.flex_id: p for p in self.scene.parts if p.deformable}
        best, best_dist = None, SUCTION_REACH_M
        for k in range(d.ncon):  # of the flexes the needle touches, the one touched nearest its tip
            geoms, flexes = d.contact.geom[k], d.contact.flex[k]
            if needle in geoms and any(f in by_flex for f in flexes):
                dist = float(np.linalg.norm(d.contact.pos[k] - tip))
                if dist < best_dist:
                    best, best_dist = by_flex[int(max(flexes))], dist
        if best is None:
            raise Failure(Outcome.MISSED, "the needle found no surface to hold")
        g = m.body("gripper").id
        R_g, p_g = d.xmat[g].reshape(3, 3), d.xpos[g]
        eqs = sorted(self.suction_eqs[best.index], key=lambda e: -d.xpos[m.eq_obj2id[e]][2])  # the top face
        for e in eqs[:SUCTION_NODES]:
            m.eq_data[e, 0:3] = R_g.T @ (d.xpos[m.eq_obj2id[e]] - p_g)  # hold each node where it is now
            m.eq_data[e, 3:6] = 0.0
            d.eq_active[e] = 1
        self._sucked = (best, eqs[:SUCTION_NODES])
        # The needle now holds the bag through the suction: its contact would push back against the hold.
        self._needle_collision = (int(m.geom_contype[needle]), int(m.geom_conaffinity[needle]))
        m.geom_contype[needle] = m.geom_conaffinity[needle] = 0
        return best.index

    def _release(self) -> None:
        for e in self.suction_eqs.get(self._sucked[0].index, []) if self._sucked else []:
            self.scene.data.eq_active[e] = 0
        self._sucked = None
        m = self.scene.model
        needle = m.geom("needle").id
        m.geom_contype[needle], m.geom_conaffinity[needle] = self._needle_collision

    def _suction_holds(self, phase: Phase) -> None:
        d = self.scene.data
        _, eqs = self._sucked
        rows = (d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & np.isin(d.efc_id, eqs)
        # Net pull on the needle (internal tension between the held nodes cancels out).
        pull = float(np.linalg.norm(d.efc_force[rows].reshape(-1, 3).sum(axis=0))) if rows.any() else 0.0
        if pull > SUCTION_CAPACITY_N:
            self._release()
            raise Failure(Outcome.SLIP, f"suction let go during {phase.value} ({pull:.1f} N pull)")

    def _execute_suction(self, grasp: GraspPose, target: int | None, place_class: str | None) -> Attempt:
        cfg, cell, d = self.config, self.scene.cell, self.scene.data
        phase = Phase.PREGRASP
        attempt = Attempt(Outcome.SUCCESS, "", phase, target)
        self._sucked = None
        try:
            T_tip = _limit_tilt(grasp.T_world_grasp, np.radians(cell.max_tool_tilt_deg))
            self._check_reach(T_tip[:3, 3])
            d.ctrl[self.scene.gripper_actuator] = robot.GRIPPER_CLOSED_CTRL  # fingers folded out of the way
            # Straight down from above the point, then the last few centimetres along the surface normal.
            T_pre = T_tip.copy()
            T_pre[:3, 3] -= T_tip[:3, 2] * SUCTION_NORMAL_APPROACH_M
            T_above = T_pre.copy()
            T_above[2, 3] = max(T_pre[2, 3], cell.approach_clearance_z, T_tip[2, 3] + cfg.pregrasp_height)
            self._move(phase, self._tcp_for_tip(T_above), cfg.speed)
            phase = Phase.APPROACH
            self._move(phase, self._tcp_for_tip(T_pre), cfg.approach_speed)
            T_press = T_tip.copy()
            T_press[:3, 3] += T_tip[:3, 2] * SUCTION_PRESS_M
            self._move(phase, self._tcp_for_tip(T_press), cfg.approach_speed, require_reach=False)
            phase = Phase.CLOSE
            held_index = self._suck()
            for _ in range(int(round(0.2 / cfg.control_dt))):
                self._step(phase)
            phase = Phase.LIFT
            self._watch = lambda: self._suction_holds(Phase.LIFT)
            yaw = float(np.arctan2(self.tcp_pose()[1, 0], self.tcp_pose()[0, 0]))
            for waypoint in cell.extraction(self._tip()):
                self._move(phase, self._tcp_for_tip(tool_down_pose(waypoint, yaw)), cfg.approach_speed * 2,
                           require_reach=False)
            lifted = [p.index for p in self.scene.parts if self._risen(p)]
            attempt.lifted_instances = lifted
            if held_index not in lifted:
                raise Failure(Outcome.SLIP, "the bag did not come up with the needle")
            judge_lift([held_index] + [i for i in lifted if i != held_index and cell.extracted(
                self.scene, self.scene.parts[i])], target)
            held = self.scene.parts[held_index]
            if not cell.extracted(self.scene, held):
                low = float(self.scene.flex_vertices(held)[:, 2].min())
                raise Failure(Outcome.SLIP, f"the bag caught on the way out (lowest point {low * 1000:.0f} mm, "
                                            f"needle tip {self._tip()[2] * 1000:.0f} mm)")
            phase = Phase.HOLD
            self._watch = lambda: self._suction_holds(Phase.HOLD)
            for _ in range(int(round(cfg.hold_s / cfg.control_dt))):
                self._step(phase)
            phase = Phase.TRANSPORT
            self._watch = lambda: self._suction_holds(Phase.TRANSPORT)
            target_place = cell.place_target(self.scene, held, place_class)
            high = max(cfg.transport_height, cell.transport_height)
            T_over = tool_down_pose(np.array([*target_place.xy, high]), yaw)
            self._move(phase, self._tcp_for_tip(T_over), cfg.speed, require_reach=False)
            phase = Phase.PLACE
            T_release = T_over.copy()
            T_release[2, 3] = min(target_place.release_z, high)
            self._move(phase, self._tcp_for_tip(T_release), cfg.approach_speed * 2, require_reach=False)
            self._watch = None
            self._release()
            for _ in range(int(round(0.8 / cfg.control_dt))):
                self._step(phase)
            failure = cell.judge_place(self.scene, held)
            if failure:
                raise Failure(Outcome.PLACE_FAIL, failure)
            attempt.reason = "lifted out, held and placed"
        except Failure as abort:
            attempt.outcome, attempt.reason = abort.outcome, abort.reason
        if self._sucked is not None:
            self._release()
        self._watch = None
        attempt.phase = phase
        attempt.phase_s = dict(self._phase_time)
        return attempt

    def execute(self, grasp: GraspPose, target_instance: int | None, surface_velocity=None,
                t_observed: float | None = None, place_class: str | None = None) -> Attempt:
        """Run one attempt.  target_instance: the part the proposer meant (for WRONG_PART).
        place_class: the class the proposer named, which picks the place target (sorting cells; never the
        held part's true class).

        surface_velocity: (3,) m/s of the surface the part rides on (a belt's speed, known to the
        cell controller); with t_observed (s, the frame's time) the grasp is intercepted."""
        if id(self.scene.model) != self._model_id:
            self._bind()
        cfg = self.config
        self._phase_time: dict[str, float] = {}
        self._watch = None
        self._q_cmd = None
        d = self.scene.data
        self._z0 = {p.index: float(self.scene.part_pose(p)[2, 3]) for p in self.scene.parts}
        self._z0_clutter = {b: float(d.xpos[b][2]) for b in self.scene.clutter_body_ids}
        if grasp.tool == "suction":
            return self._execute_suction(grasp, target_instance, place_class)
        v = np.zeros(3) if surface_velocity is None else np.asarray(surface_velocity, dtype=float)
        moving = bool(np.linalg.norm(v) > 1e-6)
        t_obs = float(d.time if t_observed is None else t_observed)
        phase = Phase.PREGRASP
        attempt = Attempt(Outcome.SUCCESS, "", phase, target_instance)
        try:
            T_grasp = self._equivalent_grasp(grasp.T_world_grasp)
            self._check_reach(T_grasp[:3, 3])
            opening = min(robot.GRIPPER_STROKE, grasp.width_m + 2 * cfg.opening_margin)
            T_pre = T_grasp.copy()
            T_pre[:3, 3] += T_grasp[:3, 2] * -cfg.pregrasp_height
            d.ctrl[self.scene.gripper_actuator] = opening
            T_lift = T_grasp.copy()
            T_lift[2, 3] += cfg.lift_height
            if moving:
                T_lift = self._intercept(T_pre, T_grasp, v, t_obs, attempt)
                phase = Phase.LIFT
            else:
                self._move(phase, T_pre, cfg.speed)
                phase = Phase.APPROACH
                self._move(phase, T_grasp, cfg.approach_speed, require_reach=False)
                phase = Phase.CLOSE
                self._gripper(phase, robot.GRIPPER_CLOSED_CTRL, cfg.close_s)
                self._check_closed(attempt)
                phase = Phase.LIFT
                self._move(phase, T_lift, cfg.approach_speed * 2, require_reach=False)
            attempt.grip_width_m = self.grip_width()
            lifted = self._lifted()
            attempt.lifted_instances = lifted
            judge_lift(lifted, target_instance, self._occluders_lifted())
            phase = Phase.HOLD
            held = self.scene.parts[lifted[0]]
            self._hand_offset0 = self._in_hand_offset(held)
            self._watch = lambda: self._ensure_held(held, Phase.HOLD)
            for _ in range(int(round(cfg.hold_s / cfg.control_dt))):
                self._step(phase)
            phase = Phase.TRANSPORT
            self._watch = lambda: self._ensure_held(held, Phase.TRANSPORT)
            target = self.scene.cell.place_target(self.scene, held, place_class)
            yaw = float(np.arctan2(T_lift[1, 0], T_lift[0, 0])) if target.yaw is None else target.yaw
            T_over = self._equivalent_grasp(tool_down_pose(np.array([*target.xy, cfg.transport_height]), yaw))
            self._move(phase, T_over, cfg.speed, require_reach=target.yaw is not None)
            phase = Phase.PLACE
            if target.release_z < cfg.transport_height - 1e-3:
                self._watch = lambda: self._ensure_held(held, Phase.PLACE)
                T_release = T_over.copy()
                T_release[2, 3] = target.release_z
                self._move(phase, T_release, cfg.approach_speed, require_reach=False)
            self._watch = None
            self._gripper(phase, opening, 0.5)
            self._move(phase, T_over, cfg.approach_speed * 2, require_reach=False)
            failure = self.scene.cell.judge_place(self.scene, held)
            if failure:
                raise Failure(Outcome.PLACE_FAIL, failure)
            attempt.reason = "lifted, held and placed"
            if cfg.retreat:
                phase = Phase.RETREAT
                self._move(phase, self.ik.fk(self.scene.start_qpos), cfg.speed, require_reach=False)
        except Failure as abort:
            attempt.outcome, attempt.reason = abort.outcome, abort.reason
        attempt.phase = phase
        attempt.phase_s = dict(self._phase_time)
        return attempt

    def _check_reach(self, p: np.ndarray) -> None:
        if not (0.2 <= np.hypot(p[0], p[1]) <= 0.85 and -0.01 <= p[2] <= 0.6):
            raise Failure(Outcome.UNREACHABLE, f"grasp at {np.round(p, 3).tolist()} m is outside the workspace")

    def _check_closed(self, attempt: Attempt) -> None:
        """MISSED where the fingers closed on nothing."""
        attempt.grip_width_m = self.grip_width()
        if attempt.grip_width_m < 0.0008:
            raise Failure(Outcome.MISSED, "fingers closed on nothing")

    # ---- interception of a moving part -----------------------------------------------------
    def _intercept(self, T_pre: np.ndarray, T_grasp: np.ndarray, v: np.ndarray, t_obs: float,
                   attempt: Attempt) -> np.ndarray:
        """PREGRASP to LIFT on a part riding at velocity v (m/s), its grasp observed at t_obs.
        Returns the lift pose reached."""
        d, cfg = self.scene.data, self.config

        def moving(T: np.ndarray):
            def at(t: float) -> np.ndarray:
                out = T.copy()
                out[:3, 3] += v * (t - t_obs)
                return out
            return at

        pre_at, grasp_at = moving(T_pre), moving(T_grasp)
        T_now = self.tcp_pose()
        duration = 0.5
        for _ in range(3):  # fixed point: time to reach where the part will be when the arm gets there
            T_goal = pre_at(d.time + duration)
            self._check_reach(T_goal[:3, 3])
            res = self.ik.solve(T_goal, self.q_arm, q_posture=self.q_arm)
            if not res.converged:
                raise Failure(Outcome.IK_FAIL, "no IK solution at the interception point")
            dist = float(np.linalg.norm(T_goal[:3, 3] - T_now[:3, 3]))
            duration = max(0.3, 1.875 * dist / cfg.speed, 1.875 * float(np.abs(res.q - self.q_arm).max()) / 1.5)
        self._check_reach(grasp_at(d.time + duration + 1.0)[:3, 3])
        self._track(Phase.PREGRASP, lambda t: T_now, pre_at, duration)
        approach = max(0.3, 1.875 * cfg.pregrasp_height / cfg.approach_speed)
        self._track(Phase.APPROACH, pre_at, grasp_at, approach)
        self._track(Phase.CLOSE, grasp_at, grasp_at, cfg.close_s, grip_to=robot.GRIPPER_CLOSED_CTRL)
        self._check_closed(attempt)
        T_lift = grasp_at(d.time + 0.3)
        T_lift[2, 3] += cfg.lift_height
        lift_s = max(0.4, 1.875 * cfg.lift_height / (2 * cfg.approach_speed))
        self._track(Phase.LIFT, grasp_at, lambda t: T_lift, lift_s)
        self._q_cmd = None
        return T_lift

    def _track(self, phase: Phase, start_at, goal_at, duration: float, grip_to: float | None = None) -> None:
        """Follow T(t) = blend(start_at(t), goal_at(t), s) with s the minimum-jerk weight over `duration` s;
        IK each control step, servo lag fed forward.  grip_to: ramp the gripper to this opening meanwhile."""
        d, cfg = self.scene.data, self.config
        act, grip = self.scene.arm_actuators, self.scene.gripper_actuator
        steps = max(1, int(np.ceil(duration / cfg.control_dt)))
        t0, g0 = d.time, float(d.ctrl[grip])
        q_prev = self._q_cmd if self._q_cmd is not None else self.q_arm
        for k in range(1, steps + 1):
            t = t0 + k * cfg.control_dt
            s = float(_min_jerk(np.array(k / steps)))
            A, B = start_at(t), goal_at(t)
            T = np.eye(4)
            T[:3, 3] = (1 - s) * A[:3, 3] + s * B[:3, 3]
            T[:3, :3] = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([A[:3, :3], B[:3, :3]])))([s]).as_matrix()[0]
            res = self.ik.solve(T, q_prev, q_posture=q_prev)
            if not res.converged:
                raise Failure(Outcome.IK_FAIL, f"IK lost the moving part in {phase.value}")
            d.ctrl[act] = res.q + self.lag_s * (res.q - q_prev) / cfg.control_dt
            if grip_to is not None:
                d.ctrl[grip] = g0 + (grip_to - g0) * min(1.0, k / steps * 1.5)
            q_prev = res.q
            self._step(phase)
        self._q_cmd = q_prev
        d.ctrl[act] = q_prev

    def go_home(self) -> None:
        """Open the gripper and drive the arm back to the home pose (after any attempt)."""
        if id(self.scene.model) != self._model_id:
            self._bind()
        self._phase_time, self._watch, self._q_cmd = {}, None, None
        try:
            self._gripper(Phase.RETREAT, robot.GRIPPER_STROKE, 0.2)
            T_now = self.tcp_pose()
            if T_now[2, 3] < 0.15:
                T_up = T_now.copy()
                T_up[2, 3] = 0.2
                self._move(Phase.RETREAT, T_up, self.config.approach_speed, require_reach=False)
            self._move(Phase.RETREAT, self.ik.fk(self.scene.start_qpos), self.config.speed, require_reach=False)
        except Failure:  # no collision-free path home: put the arm there (documented reset)
            d = self.scene.data
            d.qpos[self.scene.arm_qadr] = self.scene.start_qpos
            d.qvel[self.scene.arm_dofadr] = 0.0
            d.ctrl[self.scene.arm_actuators] = self.scene.start_qpos
            mujoco.mj_forward(self.scene.model, d)

    def _in_hand_offset(self, part) -> np.ndarray:
        """(3,) the part's position in the TCP frame, m."""
        d = self.scene.data
        R = d.site_xmat[self.tcp_site].reshape(3, 3)
        return R.T @ (d.xpos[part.body_id] - d.site_xpos[self.tcp_site])

    def _ensure_held(self, part, phase: Phase) -> None:
        """Held: touched by both fingers, or (contacts on curved parts flicker) still where it sat in the hand."""
        if part.index in self._pinched():
            return
        if np.linalg.norm(self._in_hand_offset(part) - self._hand_offset0) > IN_HAND_TOL_M:
            raise Failure(Outcome.SLIP, f"part dropped during {phase.value}")

    def _equivalent_grasp(self, T: np.ndarray) -> np.ndarray:
        """Of the two jaw directions (the gripper is symmetric), the one nearer the current tool yaw."""
        T_now = self.tcp_pose()
        flipped = T.copy()
        flipped[:3, 0] *= -1
        flipped[:3, 1] *= -1
        if rotation_angle(T_now[:3, :3], flipped[:3, :3]) < rotation_angle(T_now[:3, :3], T[:3, :3]):
            return flipped
        return T
