"""Outcome of one grasp attempt: an enum with a reason, and the execution phases."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field


class Outcome(enum.Enum):
    SUCCESS = "SUCCESS"
    SKIPPED = "SKIPPED"  # a part the task does not want was rightly left alone (a success)
    WRONG_SKIP = "WRONG_SKIP"  # a part the task wants was left alone
    MISSED = "MISSED"  # nothing between the fingers after closing
    WRONG_PART = "WRONG_PART"  # another part (or more than one) was lifted
    CENTER_OFFSET = "CENTER_OFFSET"  # missed, and the proposed centre was off the part
    COLLISION = "COLLISION"  # the arm or gripper hit the tray, bin or table
    SLIP = "SLIP"  # grasped, then lost during lift, hold or transport
    IK_FAIL = "IK_FAIL"  # no joint path to the pose
    UNREACHABLE = "UNREACHABLE"  # the pose lies outside the arm's workspace
    TIMEOUT = "TIMEOUT"  # a phase did not finish in time
    PLACE_FAIL = "PLACE_FAIL"  # released, but not where the task wants it (bin, class bin, nest)
    SIM_INVALID = "SIM_INVALID"  # the simulation became unstable or warned
    CALIBRATION = "CALIBRATION"  # failed, and the estimated camera pose moved the grasp by more than 1.5 mm

    @property
    def is_success(self) -> bool:
        return self in (Outcome.SUCCESS, Outcome.SKIPPED)


class Phase(enum.Enum):
    PREGRASP = "PREGRASP"
    APPROACH = "APPROACH"
    CLOSE = "CLOSE"
    LIFT = "LIFT"
    HOLD = "HOLD"
    TRANSPORT = "TRANSPORT"
    PLACE = "PLACE"
    RETREAT = "RETREAT"


@dataclass
class Attempt:
    """Result of one execution.  phase_s: simulated seconds spent per phase."""

    outcome: Outcome
    reason: str
    phase: Phase
    target_instance: int | None
    lifted_instances: list[int] = field(default_factory=list)
    phase_s: dict[str, float] = field(default_factory=dict)
    grip_width_m: float | None = None

    def to_dict(self) -> dict:
        return {
            "outcome": self.outcome.value, "reason": self.reason, "phase": self.phase.value,
            "target_instance": self.target_instance, "lifted_instances": self.lifted_instances,
            "phase_s": {k: round(v, 4) for k, v in self.phase_s.items()},
            "grip_width_m": self.grip_width_m,
        }
