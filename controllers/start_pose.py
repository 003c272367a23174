"""The arm's start pose of a scene, solved by IK here and handed to the Scene (sim solves no IK).

Home: the tool pointing down at sim.robot.HOME_TCP (the UR5e's keyframe; the Jaco's solved from a guess
near Kinova's home posture).  Start: home, or the pose sim.scene.start_tcp names (the wrist camera above
the pick area, a workcell's ready position).  Solutions are cached by robot and position.
"""

from __future__ import annotations

import numpy as np

from binpick.controllers.ik import ArmIK
from binpick.sim import robot
from binpick.sim.cells import make_workcell
from binpick.sim.config import SceneConfig
from binpick.sim.errors import ConfigError
from binpick.sim.poses import tool_down_pose
from binpick.sim.scene import Scene, start_tcp

_SOLVED: dict[tuple, np.ndarray | None] = {}  # (robot, position rounded to 1 um) -> joint angles, None: no solution


def _solve(robot_name: str, position, guess: np.ndarray) -> np.ndarray | None:
    key = (robot_name, *np.round(position, 6))
    if key not in _SOLVED:
        res = ArmIK(robot=robot_name).solve(tool_down_pose(np.asarray(position, dtype=float), 0.0), guess)
        _SOLVED[key] = res.q.copy() if res.converged else None
    return None if _SOLVED[key] is None else _SOLVED[key].copy()


def home_qpos(robot_name: str = "ur5e") -> np.ndarray:
    """Arm joint angles (rad) with the tool pointing down at HOME_TCP."""
    if robot_name == "ur5e":
        return robot.HOME_QPOS.copy()
    q = _solve(robot_name, robot.HOME_TCP, robot.JACO_HOME_GUESS)
    if q is None:
        raise RuntimeError(f"no IK solution for the {robot_name} home pose")
    return q


def start_qpos(config: SceneConfig) -> np.ndarray:
    """The arm's joint angles (rad) at the start of every trial of scenes of this config."""
    home = home_qpos(config.robot)
    position = start_tcp(config, make_workcell(config))
    if position is None:
        return home
    q = _solve(config.robot, position, home)
    if q is None:
        raise ConfigError(f"robot {config.robot} cannot reach the start pose of the {config.workcell} cell "
                          f"({np.round(position, 3).tolist()} m; camera_mount={config.camera_mount}); use another "
                          "robot or camera_mount")
    return q


def make_scene(config: SceneConfig) -> Scene:
    """A Scene of this config with its arm's start pose solved."""
    return Scene(config, start_qpos=start_qpos(config))
