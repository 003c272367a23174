"""The parallel two-finger gripper: close, check the part is still held, release."""

from __future__ import annotations

import numpy as np

from controllers.checks import ContactMap, Heights
from controllers.judge import Failure, Outcome, Phase
from controllers.motion import Motion
from sim import robot

IN_HAND_TOL_M = 0.01  # a held part that shifted this far in the hand has slipped


class Fingers:
    def __init__(self, motion: Motion, contacts: ContactMap, close_s: float) -> None:
        self.motion, self.contacts, self.close_s = motion, contacts, close_s
        self.hand_offset0: np.ndarray | None = None  # the held part's place in the hand when HOLD began

    def close(self, phase: Phase) -> float:
        """Close on the part; returns the finger opening then, m (checks.check_closed tells a miss)."""
        self.motion.fingers(phase, robot.GRIPPER_CLOSED_CTRL, self.close_s)
        return self.motion.grip_width()

    def lifted(self, heights: Heights) -> list[int]:
        """Instances that rose and that both fingers touch."""
        pinched = self.contacts.pinched()
        return [p.index for p in self.motion.scene.parts if heights.risen(p) and p.index in pinched]

    def hold(self, part) -> None:
        """Remember where `part` sits in the hand (check_held compares with it)."""
        self.hand_offset0 = self._in_hand_offset(part)

    def check_held(self, part, phase: Phase) -> None:
        """Held: touched by both fingers, or (contacts on curved parts flicker) still where it sat in the hand."""
        if part.index in self.contacts.pinched():
            return
        if np.linalg.norm(self._in_hand_offset(part) - self.hand_offset0) > IN_HAND_TOL_M:
            raise Failure(Outcome.SLIP, f"part dropped during {phase.value}")

    def release(self, phase: Phase, opening: float) -> None:
        self.motion.fingers(phase, opening, 0.5)

    def _in_hand_offset(self, part) -> np.ndarray:
        """(3,) the part's position in the TCP frame, m."""
        d, site = self.motion.scene.data, self.motion.tcp_site
        R = d.site_xmat[site].reshape(3, 3)
        return R.T @ (d.xpos[part.body_id] - d.site_xpos[site])
