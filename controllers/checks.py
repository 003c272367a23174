"""What the executor checks while it runs: collisions of the robot with the workcell, which parts both
fingers touch, whether a part rose, the workspace, and a grip that closed on nothing."""

from __future__ import annotations

import numpy as np

from binpick.controllers.judge import RISE_M, Failure, Outcome
from binpick.sim import robot
from binpick.sim.physics import contacts_at
from binpick.sim.scene import Scene

WORKSPACE_RADIUS_M = (0.2, 0.85)  # reachable distance of a grasp from the arm's base axis, both arms
WORKSPACE_Z_M = (-0.01, 0.6)  # reachable grasp heights, world m
CLOSED_ON_NOTHING_M = 0.0008  # a finger opening below this after closing: the fingers met each other


class ContactMap:
    """The geoms of a compiled scene by role (robot, fingers, fixed workcell, floors, parts), and the
    checks that read the contacts of its current state."""

    def __init__(self, scene: Scene) -> None:
        m = scene.model
        self.scene = scene
        robot_bodies = set(robot.robot_body_ids(m).tolist())
        self.robot_geom = np.array([m.geom_bodyid[g] in robot_bodies for g in range(m.ngeom)])
        finger_bodies = {m.body("left_finger").id, m.body("right_finger").id}
        self.finger_geom = np.array([m.geom_bodyid[g] in finger_bodies for g in range(m.ngeom)])
        movable = {g for p in scene.parts for g in p.geom_ids}
        movable |= {g for g in range(m.ngeom) if m.geom_bodyid[g] in set(scene.clutter_body_ids)}
        self.env_geom = np.array([(not self.robot_geom[g]) and g not in movable for g in range(m.ngeom)])
        self.floor_geom = np.zeros(m.ngeom, bool)
        for name in scene.cell.floor_geoms:
            self.floor_geom[m.geom(name).id] = True
        self.left_geom = m.geom_bodyid == m.body("left_finger").id
        self.right_geom = m.geom_bodyid == m.body("right_finger").id
        self._scratch = None  # arm_clear's MjData, made once
        self.part_of_geom = np.full(m.ngeom, -1)
        for p in scene.parts:
            self.part_of_geom[list(p.geom_ids)] = p.index
        # (ngeom, ngeom) bool: robot geom a touching geom b is a collision (checked every control step)
        self.collides = (self.robot_geom[:, None] & self.env_geom[None, :]
                         & ~(self.finger_geom[:, None] & self.floor_geom[None, :]))
        # the same, either way round, flat at a * ngeom + b: one lookup a contact
        self._collides_flat = (self.collides | self.collides.T).ravel()
        self._pair_stride = np.array([m.ngeom, 1], dtype=np.int32)
        self._has_flex = m.nflex > 0

    def check_collision(self) -> None:
        """COLLISION where the robot touches the workcell (fingertips on its floors excepted)."""
        g = _geom_pairs(self.scene.data, self._has_flex)  # touching a soft part is allowed
        if not self._collides_flat.take(g @ self._pair_stride).any():
            return
        for a, b in ((g[:, 0], g[:, 1]), (g[:, 1], g[:, 0])):  # which contact, named the way round it was
            hit = self.collides[a, b]
            if hit.any():
                k = int(np.argmax(hit))
                m = self.scene.model
                raise Failure(Outcome.COLLISION, f"{_geom_label(m, int(a[k]))} touched {_geom_label(m, int(b[k]))}")

    def arm_clear(self, q_arm: np.ndarray) -> bool:
        """Whether the arm at joint angles q_arm (6,) rad, the rest of the scene as it is, touches no fixed
        part of the workcell (sim.physics.contacts_at: the simulation is not changed)."""
        scene = self.scene
        qpos = scene.data.qpos.copy()
        qpos[scene.arm_qadr] = q_arm
        self._scratch = contacts_at(scene.model, qpos, self._scratch)
        g = _geom_pairs(self._scratch, self._has_flex)
        return not any((self.robot_geom[a] & self.env_geom[b] & ~self.floor_geom[b]).any()
                       for a, b in ((g[:, 0], g[:, 1]), (g[:, 1], g[:, 0])))

    def pinched(self) -> set[int]:
        """Instances touched by both fingers now."""
        g = _geom_pairs(self.scene.data, self._has_flex)
        left, right = set(), set()
        for a, b in g[self.finger_geom.take(g).any(axis=1)].tolist():  # the few contacts of a finger
            for finger, part in ((a, self.part_of_geom[b]), (b, self.part_of_geom[a])):
                if part >= 0:
                    if self.left_geom[finger]:
                        left.add(int(part))
                    elif self.right_geom[finger]:
                        right.add(int(part))
        return left & right


def _geom_pairs(d, has_flex: bool) -> np.ndarray:
    """(n, 2) geom ids of the contacts in MjData d between two geoms: a contact with a flex (a soft part), which
    has no geom, is left out (looked for only in a model with a flex: this runs every control step)."""
    g = d.contact.geom[: d.ncon]
    return g[(g >= 0).all(axis=1)] if has_flex and d.ncon and g.min() < 0 else g


class Heights:
    """Where the parts and occluders were when the attempt began, to tell which of them rose."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        d = scene.data
        self.part_z0 = {p.index: float(scene.part_pose(p)[2, 3]) for p in scene.parts}
        self.clutter_z0 = {b: float(d.xpos[b][2]) for b in scene.clutter_body_ids}

    def risen(self, part) -> bool:
        return self.scene.part_pose(part)[2, 3] >= self.part_z0[part.index] + RISE_M

    def occluders_lifted(self) -> int:
        """Occluders (labels, cables) risen RISE_M with the gripper."""
        d = self.scene.data
        return sum(float(d.xpos[b][2]) >= self.clutter_z0[b] + RISE_M for b in self.scene.clutter_body_ids)


def check_reach(p: np.ndarray) -> None:
    """UNREACHABLE where a grasp position (world m) is outside the arms' workspace."""
    if not (WORKSPACE_RADIUS_M[0] <= np.hypot(p[0], p[1]) <= WORKSPACE_RADIUS_M[1]
            and WORKSPACE_Z_M[0] <= p[2] <= WORKSPACE_Z_M[1]):
        raise Failure(Outcome.UNREACHABLE, f"grasp at {np.round(p, 3).tolist()} m is outside the workspace")


def check_closed(grip_width_m: float) -> None:
    """MISSED where the fingers closed on nothing."""
    if grip_width_m < CLOSED_ON_NOTHING_M:
        raise Failure(Outcome.MISSED, "fingers closed on nothing")


def _geom_label(m, geom: int) -> str:
    """A geom's name, or its body's where it has none (the arm's link geoms)."""
    return m.geom(geom).name or f"{m.body(int(m.geom_bodyid[geom])).name} (body)"
