"""What the phases of one attempt share, whichever the tool."""

from __future__ import annotations

from binpick.controllers.checks import Heights
from binpick.controllers.judge import Attempt, Phase
from binpick.detector.candidates import GraspPose


class ToolAttempt:
    """One attempt's phases; `phase` is the one running, `done` ends the sequence early."""

    def __init__(self, ex, grasp: GraspPose, attempt: Attempt, place_class: str | None) -> None:
        self.ex, self.grasp, self.attempt, self.place_class = ex, grasp, attempt, place_class
        self.cfg, self.scene, self.motion = ex.config, ex.scene, ex.motion
        self.cell = ex.scene.cell
        self.heights = Heights(ex.scene)
        self.phase = Phase.PREGRASP
        self.done = False
