"""S2's needle (suction) gripper on soft bags: take hold of the surface at the needle tip, check the hold,
let go.

The one place the executor changes the model: holding connects the bag's top nodes to the gripper (their
connect equalities get eq_data and are switched on) and takes the needle out of collision (its contact
would push back against the hold); release() undoes both.  The executor releases after every attempt.
"""

from __future__ import annotations

import mujoco
import numpy as np

from controllers.judge import Failure, Outcome, Phase
from controllers.motion import Motion
from sim.scene import SUCTION_SITE

SUCTION_REACH_M = 0.032  # the needle takes hold of a surface it touches this close to its tip
SUCTION_NODES = 4  # the bag's nodes nearest the tip that the suction holds
SUCTION_CAPACITY_N = 40.0  # the needle gripper lets go beyond this net pull on the held bag, N
SUCTION_PRESS_M = 0.004  # the needle presses this far past the detected surface
SUCTION_NORMAL_APPROACH_M = 0.04  # the last stretch of the approach runs along the surface normal
SUCTION_SETTLE_S = 0.2  # hold still this long once the needle holds
SUCTION_RELEASE_S = 0.8  # wait this long after letting go over the place target


class Suction:
    def __init__(self, motion: Motion) -> None:
        self.motion = motion
        scene = motion.scene
        m = scene.model
        self.tip_offset = float(m.site_pos[m.site(SUCTION_SITE).id][2] - m.site_pos[motion.tcp_site][2])
        self.equalities = {p.index: [e for e in range(m.neq) if m.eq_type[e] == mujoco.mjtEq.mjEQ_CONNECT
                                     and m.eq_obj2id[e] in p.node_body_ids]
                           for p in scene.parts if p.deformable}  # deformable part -> its nodes' equalities
        self.needle = m.geom("needle").id
        self.needle_collision = (int(m.geom_contype[self.needle]), int(m.geom_conaffinity[self.needle]))
        self.held: tuple | None = None  # (part, the equalities holding it)

    def tcp_for_tip(self, T_tip: np.ndarray) -> np.ndarray:
        """TCP (fingertip) pose that puts the needle tip at T_tip (tool z along the needle)."""
        T = T_tip.copy()
        T[:3, 3] -= T_tip[:3, 2] * self.tip_offset
        return T

    def tip(self) -> np.ndarray:
        T = self.motion.tcp_pose()
        return T[:3, 3] + T[:3, 2] * self.tip_offset

    def close(self) -> int:
        """Hold the soft part whose surface touches the needle tip: connect its top nodes to the gripper.
        Returns its instance; MISSED where the needle touches none."""
        scene = self.motion.scene
        m, d = scene.model, scene.data
        tip = self.tip()
        by_flex = {p.flex_id: p for p in scene.parts if p.deformable}
        best, best_dist = None, SUCTION_REACH_M
        for k in range(d.ncon):  # of the flexes the needle touches, the one touched nearest its tip
            geoms, flexes = d.contact.geom[k], d.contact.flex[k]
            if self.needle in geoms and any(f in by_flex for f in flexes):
                dist = float(np.linalg.norm(d.contact.pos[k] - tip))
                if dist < best_dist:
                    best, best_dist = by_flex[int(max(flexes))], dist
        if best is None:
            raise Failure(Outcome.MISSED, "the needle found no surface to hold")
        g = m.body("gripper").id
        R_g, p_g = d.xmat[g].reshape(3, 3), d.xpos[g]
        eqs = sorted(self.equalities[best.index], key=lambda e: -d.xpos[m.eq_obj2id[e]][2])  # the top face
        for e in eqs[:SUCTION_NODES]:
            m.eq_data[e, 0:3] = R_g.T @ (d.xpos[m.eq_obj2id[e]] - p_g)  # hold each node where it is now
            m.eq_data[e, 3:6] = 0.0
            d.eq_active[e] = 1
        self.held = (best, eqs[:SUCTION_NODES])
        m.geom_contype[self.needle] = m.geom_conaffinity[self.needle] = 0
        return best.index

    def check_held(self, phase: Phase) -> None:
        """SLIP (and the hold let go) where the net pull on the needle exceeds its capacity."""
        d = self.motion.scene.data
        _, eqs = self.held
        rows = (d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & np.isin(d.efc_id, eqs)
        # Net pull on the needle (internal tension between the held nodes cancels out).
        pull = float(np.linalg.norm(d.efc_force[rows].reshape(-1, 3).sum(axis=0))) if rows.any() else 0.0
        if pull > SUCTION_CAPACITY_N:
            self.release()
            raise Failure(Outcome.SLIP, f"suction let go during {phase.value} ({pull:.1f} N pull)")

    def release(self) -> None:
        """Let go: the held nodes' equalities off and the needle back in collision (a no-op when not holding)."""
        if self.held is None:
            return
        scene = self.motion.scene
        for e in self.equalities.get(self.held[0].index, []):
            scene.data.eq_active[e] = 0
        self.held = None
        m = scene.model
        m.geom_contype[self.needle], m.geom_conaffinity[self.needle] = self.needle_collision

