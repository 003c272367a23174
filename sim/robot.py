"""The arms (UR5e from assets/robot/ur5e_gripper.xml, or dm_control's Kinova Jaco) with the parallel
gripper: names and handles shared by both, specs, robot-only models for IK, and home poses."""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass
from pathlib import Path

import dm_control
import mujoco
import numpy as np

from binpick.assets import ROBOT_XML
from binpick.sim.errors import ConfigError

ARM_JOINTS: tuple[str, ...] = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
ARM_ACTUATORS = ARM_JOINTS
GRIPPER_ACTUATOR = "gripper"
FINGER_JOINTS: tuple[str, ...] = ("left_finger", "right_finger")
PAD_GEOMS: tuple[str, ...] = ("left_pad", "right_pad")
TCP_SITE = "tcp"
ROBOT_ROOT_BODY = "base"
GRIPPER_STROKE = 0.085  # m, full opening
PAD_SIZE_M = (0.004, 0.014)  # m, a finger pad's thickness along the jaw and width across it (the MJCF's pads)
JAW_MARGIN_M = 0.008  # m, the jaw opens this much beyond the part on each side before closing
PALM_M = (0.065, 0.05)  # the palm's half-length along the jaw and its width across, with 10 mm slack, m
PALM_ABOVE_TIP_M = 0.05  # the palm's underside stands this far above the fingertips (the MJCF's fingers), m
GRIPPER_CLOSED_CTRL = 0.0  # m, commanded opening when closing on a part
HOME_KEY = "home"


ROBOTS = ("ur5e", "jaco")
"""Arms the scenes offer (`--set robot=jaco`); each carries the same parallel gripper."""
JACO_XML = Path(dm_control.__file__).parent / "third_party" / "kinova" / "jaco_arm.xml"
JACO_JOINTS = tuple(f"joint_{i}" for i in range(1, 7))
JACO_WRIST_QUAT = (0.0, 0.70710678, 0.70710678, 0.0)  # dm_control's `wristsite`: the hand mount, z outwards
JACO_HOME_GUESS = np.array([4.8, 2.9, 1.0, 4.2, 1.4, 1.3])  # rad, near Kinova's home posture
HOME_TCP = (0.25, -0.25, 0.35)  # m: the tool waits here, pointing down, out of the top camera's view
_EMPTY_PREFIX_WARNING = "Attaching a spec with an empty prefix"  # expected in _jaco_spec: names are kept on purpose


@dataclass(frozen=True)
class MotionLimits:
    """What a planned move of an arm may reach: joint_speed rad/s and joint_accel rad/s^2 (each joint),
    tcp_speed m/s and tcp_accel m/s^2 (the tool centre point)."""

    joint_speed: float
    joint_accel: float
    tcp_speed: float
    tcp_accel: float


MOTION_LIMITS = {
    # UR5e: 180 deg/s on every joint (Universal Robots' UR5e datasheet; ur_description's joint_limits.yaml: 3.14
    # rad/s) and its typical 1 m/s at the tool.  UR publishes no acceleration limit: the two caps are binpick's;
    # with them the position servos (their lag fed forward) track bin-v0's moves to within 16 mrad (measured).
    "ur5e": MotionLimits(joint_speed=np.pi, joint_accel=8.0, tcp_speed=1.0, tcp_accel=4.0),
    # Kinova's own limits were not at hand: the Jaco keeps binpick's earlier caps, no acceleration cap.
    "jaco": MotionLimits(joint_speed=1.5, joint_accel=np.inf, tcp_speed=0.6, tcp_accel=np.inf),
}


def _attach_quietly(frame, body) -> None:
    """frame.attach_body without MuJoCo's empty-prefix warning (printed by the C library)."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: None if _EMPTY_PREFIX_WARNING in msg else print(f"WARNING: {msg}"))
    try:
        frame.attach_body(body, "", "")
    finally:
        mujoco.set_mju_user_warning(previous)


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """spec.compile() without the bindings' empty-prefix UserWarning of a spec holding _attach_quietly's body."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=_EMPTY_PREFIX_WARNING)
        return spec.compile()


def _check(name: str) -> None:
    if name not in ROBOTS:
        raise ConfigError(f"unknown robot {name!r}; valid: {', '.join(ROBOTS)}")


def _jaco_spec() -> mujoco.MjSpec:
    """dm_control's Kinova Jaco arm with our gripper at its wrist, joints and actuators named as the UR5e's."""
    spec = mujoco.MjSpec.from_file(str(JACO_XML))
    # Absolute mesh folder: a scene with soft bags is compiled again from its XML text, away from this file.
    spec.meshdir = str(JACO_XML.parent / spec.meshdir)
    ur = mujoco.MjSpec.from_file(str(ROBOT_XML))
    spec.body("b_base").name = ROBOT_ROOT_BODY
    for exclude in spec.excludes:
        exclude.bodyname1 = ROBOT_ROOT_BODY if exclude.bodyname1 == "b_base" else exclude.bodyname1
    for old, new in zip(JACO_JOINTS, ARM_JOINTS, strict=True):
        joint = spec.joint(old)
        joint.name = new
        joint.armature = 0.1  # dm_control's 4 / 2 kg m^2 steady its torque-driven arm; ours has position servos
    for body in spec.bodies:
        body.gravcomp = 1.0
    for geom in spec.geoms:  # the robot's collision scheme: hits the world, never itself
        geom.contype, geom.conaffinity = 2, 1
    frame = spec.body("b_6").add_frame(quat=list(JACO_WRIST_QUAT))
    _attach_quietly(frame, ur.body("gripper"))  # no prefix: the gripper's names stay as the code knows them
    # The attached gripper brings along what the UR5e file holds around it: its tendon, coupling equality and
    # actuators (the arm's bind to the renamed Jaco joints) and its keyframe (UR5e-sized: dropped).
    for key in list(spec.keys):
        spec.delete(key)
    for actuator in spec.actuators:
        if actuator.name in ARM_JOINTS:  # the Jaco's torque limits: 40 N m on the large joints, 15 on the small
            limit = 40.0 if ARM_JOINTS.index(actuator.name) < 3 else 15.0
            actuator.forcerange = [-limit, limit]
            actuator.ctrlrange = [-4 * np.pi, 4 * np.pi]
    return spec


def robot_spec(name: str = "ur5e") -> mujoco.MjSpec:
    """A fresh spec of the named arm with its gripper (no keyframe: scenes set their own state)."""
    _check(name)
    if name == "jaco":
        return _jaco_spec()
    spec = mujoco.MjSpec.from_file(str(ROBOT_XML))
    spec.delete(spec.key(HOME_KEY))
    return spec


@functools.cache
def _compiled(name: str) -> mujoco.MjModel:
    return compile_spec(robot_spec(name))


def robot_model(name: str = "ur5e") -> mujoco.MjModel:
    """The robot alone (no parts, no free joints): the model IK solves on."""
    return _compiled(name)


def _ur5e_home() -> np.ndarray:
    model = mujoco.MjSpec.from_file(str(ROBOT_XML)).compile()
    return model.key(HOME_KEY).qpos[[model.joint(j).qposadr[0] for j in ARM_JOINTS]].copy()


HOME_QPOS = _ur5e_home()
"""UR5e joint angles (rad) of the `home` keyframe: tool down, out of the top camera's view."""


def robot_body_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of every body in the robot's subtree (base included)."""
    root = model.body(ROBOT_ROOT_BODY).id
    ids = [b for b in range(model.nbody) if _has_ancestor(model, b, root)]
    return np.array(ids, dtype=int)


def _has_ancestor(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = model.body_parentid[body]
    return ancestor == 0
