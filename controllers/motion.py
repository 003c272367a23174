"""Arm and finger motion of one attempt: straight-line IK plans played back with a minimum-jerk time law
through the arm's position servos, tracking of moving goals, and finger ramps.  Every control step goes
through the executor's `step(phase)` (physics, checks, timeouts)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from binpick.controllers.ik import ArmIK
from binpick.controllers.judge import Failure, Outcome, Phase
from binpick.sim import robot
from binpick.sim.poses import rotation_angle
from binpick.sim.scene import Scene

MIN_JERK_PEAK_SPEED = 1.875  # peak speed x duration / distance of a minimum-jerk move (15/8)
MIN_JERK_PEAK_ACCEL = 10 / np.sqrt(3)  # peak acceleration x duration^2 / distance of a minimum-jerk move
MIN_MOVE_S = 0.1  # the shortest planned move, s
STILL_SPEED_M_S = 0.01  # a released part moving slower than this has come to rest
MAX_WAYPOINT_TURN_RAD = 0.15  # orientation change between IK waypoints
MAX_WAYPOINT_JUMP_RAD = 0.5  # a joint moving more between waypoints means the IK changed configuration


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk weight of progress s in [0, 1]."""
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def min_jerk_rate(s: np.ndarray) -> np.ndarray:
    """d min_jerk / ds."""
    return 30 * s**2 - 60 * s**3 + 30 * s**4


def path_at(s: np.ndarray, s_grid: np.ndarray, path: np.ndarray) -> np.ndarray:
    """(M, J) the path (N, J) at progresses s (M,), linear between its rows at s_grid (N,, increasing):
    np.interp of every column at every s, with its arithmetic (bit for bit), in one step."""
    s = np.asarray(s, dtype=float)
    j = np.clip(np.searchsorted(s_grid, s, side="right") - 1, 0, len(s_grid) - 2)
    q = (path[j + 1] - path[j]) / (s_grid[j + 1] - s_grid[j])[:, None] * (s - s_grid[j])[:, None] + path[j]
    q[s >= s_grid[-1]] = path[-1]
    q[s <= s_grid[0]] = path[0]
    return q


def min_jerk_duration(distance, speed, accel) -> float:
    """The shortest duration, s, of minimum-jerk moves over `distance` (scalar or per-axis array) whose peak
    speed stays within `speed` and peak acceleration within `accel` (same units per second, per second^2)."""
    distance = np.abs(np.asarray(distance, dtype=float))
    return float(np.max(np.maximum(MIN_JERK_PEAK_SPEED * distance / speed,
                                   np.sqrt(MIN_JERK_PEAK_ACCEL * distance / accel)), initial=0.0))


def limit_tilt(T: np.ndarray, max_tilt: float) -> np.ndarray:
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


class Motion:
    """Moves the arm and fingers of `scene`; `config` is the executor's (speeds m/s, times s).  Planned moves
    are timed by the arm's MotionLimits (sim.robot) and the config's speed for the move, whichever is lower."""

    def __init__(self, scene: Scene, ik: ArmIK, config, step: Callable[[Phase], None]) -> None:
        self.scene, self.ik, self.config, self.step = scene, ik, config, step
        m = scene.model
        self.tcp_site = m.site(robot.TCP_SITE).id
        self.finger_qadr = [m.joint(j).qposadr[0] for j in robot.FINGER_JOINTS]
        act = scene.arm_actuators
        self.lag_s = -m.actuator_biasprm[act, 2] / m.actuator_gainprm[act, 0]  # kv / kp per arm servo
        self.limits = robot.MOTION_LIMITS[scene.config.robot]
        self.q_cmd: np.ndarray | None = None  # the last commanded joint target (None: where the arm is)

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

    def duration(self, dist_m: float, speed: float, joint_rad, shortest: float = MIN_MOVE_S,
                 accel: float = np.inf) -> float:
        """Seconds of a minimum-jerk move of the tool over dist_m (m, at most `speed` m/s and `accel` m/s^2) and
        of the joints over joint_rad (rad, each joint's travel, (6,) or the largest), within the arm's limits."""
        lim = self.limits
        return max(shortest, min_jerk_duration(dist_m, min(speed, lim.tcp_speed), min(accel, lim.tcp_accel)),
                   min_jerk_duration(joint_rad, lim.joint_speed, lim.joint_accel))

    def plan(self, T_goal: np.ndarray, q_start: np.ndarray) -> list[np.ndarray]:
        """IK waypoints along the straight line (position) and slerp (orientation) to T_goal."""
        T_start = self.ik.fk(q_start)
        dist = float(np.linalg.norm(T_goal[:3, 3] - T_start[:3, 3]))
        ang = rotation_angle(T_start[:3, :3], T_goal[:3, :3])
        n = max(2, int(np.ceil(max(dist / self.config.waypoint_step, ang / MAX_WAYPOINT_TURN_RAD))) + 1)
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T_start[:3, :3], T_goal[:3, :3]])))
        path, q = [q_start.copy()], q_start.copy()
        s_grid = np.linspace(0.0, 1.0, n)[1:]
        for s, R in zip(s_grid, slerp(s_grid).as_matrix(), strict=True):
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = T_start[:3, 3] + s * (T_goal[:3, 3] - T_start[:3, 3])
            res = self.ik.solve(T, q, q_posture=q)
            if not res.converged:
                raise Failure(Outcome.IK_FAIL, f"IK did not converge ({res.pos_err * 1000:.1f} mm, "
                                               f"{np.degrees(res.rot_err):.1f} deg)")
            if np.abs(res.q - q).max() > MAX_WAYPOINT_JUMP_RAD:
                raise Failure(Outcome.IK_FAIL, "IK path jumps between configurations")
            path.append(res.q)
            q = res.q
        return path

    def move(self, phase: Phase, T_goal: np.ndarray, speed: float, require_reach: bool = True,
             accel: float = np.inf) -> None:
        """Plan to T_goal and play the plan back (the tool at most `speed` m/s and `accel` m/s^2); then wait (at
        most move_timeout_s) for the arm to settle."""
        path = np.array(self.plan(T_goal, self.q_arm if self.q_cmd is None else self.q_cmd))
        dist = float(np.linalg.norm(T_goal[:3, 3] - self.ik.fk(path[0])[:3, 3]))
        joint_dist = np.abs(np.diff(path, axis=0)).sum(axis=0)
        duration = self.duration(dist, speed, joint_dist, accel=accel)
        steps = max(1, int(np.ceil(duration / self.config.control_dt)))
        act = self.scene.arm_actuators
        for ctrl in self._playback(path, steps, duration):
            self.scene.data.ctrl[act] = ctrl
            self.step(phase)
        self.scene.data.ctrl[act] = path[-1]
        self.q_cmd = path[-1]
        waited = 0.0
        while np.abs(self.q_arm - path[-1]).max() > self.config.settle_tol:
            if waited >= self.config.move_timeout_s:
                if require_reach:
                    raise Failure(Outcome.TIMEOUT, f"{phase.value}: arm did not reach its target in time")
                break
            self.step(phase)
            waited += self.config.control_dt

    def _playback(self, path: np.ndarray, steps: int, duration: float) -> np.ndarray:
        """(steps, J) the arm commands of playing `path` (N, J) back over `duration` s in `steps` control
        steps: the path at the minimum-jerk progress of each step, plus the servo lag fed forward (its speed
        along the path's segment there times the lag).  Each row is what path_at and the time law give for
        that step alone, element for element."""
        x = np.arange(1, steps + 1) / steps
        s, rate = min_jerk(x), min_jerk_rate(x)
        s_grid = np.linspace(0.0, 1.0, len(path))
        slopes = np.diff(path, axis=0) / np.diff(s_grid)[:, None]  # dq/ds of each waypoint segment
        q = path_at(s, s_grid, path)
        segment = np.minimum((s * (len(path) - 1)).astype(int), len(path) - 2)
        return q + self.lag_s * (slopes[segment] * rate[:, None] / duration)

    def fingers(self, phase: Phase, opening: float, duration: float) -> None:
        """Ramp the commanded finger opening to `opening` (m) at the finger speed, then hold it."""
        d, act = self.scene.data, self.scene.gripper_actuator
        start = float(d.ctrl[act])
        ramp = max(1, int(np.ceil(abs(opening - start) / self.config.finger_speed / self.config.control_dt)))
        for k in range(1, max(ramp, int(round(duration / self.config.control_dt))) + 1):
            d.ctrl[act] = start + (opening - start) * min(1.0, k / ramp)
            self.step(phase)

    def wait(self, phase: Phase, seconds: float) -> None:
        for _ in range(int(round(seconds / self.config.control_dt))):
            self.step(phase)

    def wait_still(self, phase: Phase, body_id: int, longest_s: float) -> None:
        """Step until body `body_id` moves slower than STILL_SPEED_M_S (at most longest_s)."""
        d, waited = self.scene.data, 0.0
        while waited < longest_s and np.linalg.norm(d.cvel[body_id, 3:]) > STILL_SPEED_M_S:
            self.step(phase)
            waited += self.config.control_dt

    def track(self, phase: Phase, start_at, goal_at, duration: float, grip_to: float | None = None) -> None:
        """Follow T(t) = blend(start_at(t), goal_at(t), s) with s the minimum-jerk weight over `duration` s;
        IK each control step, servo lag fed forward.  grip_to: ramp the gripper to this opening meanwhile."""
        d, cfg = self.scene.data, self.config
        act, grip = self.scene.arm_actuators, self.scene.gripper_actuator
        steps = max(1, int(np.ceil(duration / cfg.control_dt)))
        t0, g0 = d.time, float(d.ctrl[grip])
        q_prev = self.q_cmd if self.q_cmd is not None else self.q_arm
        slerp, rotations = None, None  # made again only when an end's orientation changes (a belt only translates)
        for k in range(1, steps + 1):
            t = t0 + k * cfg.control_dt
            s = float(min_jerk(np.array(k / steps)))
            A, B = start_at(t), goal_at(t)
            T = np.eye(4)
            T[:3, 3] = (1 - s) * A[:3, 3] + s * B[:3, 3]
            if rotations is None or not (np.array_equal(A[:3, :3], rotations[0])
                                         and np.array_equal(B[:3, :3], rotations[1])):
                rotations = np.stack([A[:3, :3], B[:3, :3]])
                slerp = Slerp([0.0, 1.0], Rotation.from_matrix(rotations))
            T[:3, :3] = slerp([s]).as_matrix()[0]
            res = self.ik.solve(T, q_prev, q_posture=q_prev)
            if not res.converged:
                raise Failure(Outcome.IK_FAIL, f"IK lost the moving part in {phase.value}")
            d.ctrl[act] = res.q + self.lag_s * (res.q - q_prev) / cfg.control_dt
            if grip_to is not None:
                d.ctrl[grip] = g0 + (grip_to - g0) * min(1.0, k / steps * 1.5)
            q_prev = res.q
            self.step(phase)
        self.q_cmd = q_prev
        d.ctrl[act] = q_prev

    def equivalent_grasp(self, T: np.ndarray) -> np.ndarray:
        """Of the two jaw directions (the gripper is symmetric), the one nearer the current tool yaw."""
        T_now = self.tcp_pose()
        flipped = T.copy()
        flipped[:3, 0] *= -1
        flipped[:3, 1] *= -1
        if rotation_angle(T_now[:3, :3], flipped[:3, :3]) < rotation_angle(T_now[:3, :3], T[:3, :3]):
            return flipped
        return T
