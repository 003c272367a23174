"""The judge: every outcome a grasp attempt can have, and every rule that decides it.

Outcomes (a trial succeeds only with SUCCESS or SKIPPED):

- SUCCESS: the intended part was lifted >= 5 cm with both fingers on it (or the needle holding it), held
  1 s, and released where the workcell wants it (the bin, the bin of the class the proposer named, its
  nest or slot within tolerance, out of the drum into the basket), with no collision on the way.
- SKIPPED: the proposer saw the part and classified it as a type the task does not pick, and the part
  is indeed of such a type (S3's skip types).  A success.
- WRONG_SKIP: the proposer classified the part under its best candidate as a skip type, but the task
  wants that part.
- NO_DETECTION: the proposer returned no candidate at all (nothing proposed is never a success, whatever
  lies in view).
- MISSED: the fingers (or the needle) closed on nothing; also a candidate whose centre has no depth
  reading to lift it with, and a skip call that points at no part.
- CENTER_OFFSET: MISSED, and the proposed centre lay more than half the part's width off the part's
  true grasp centre.
- WRONG_PART: something other than the intended part came up: a neighbour, more than one part, or an
  occluder (a paper label, a piece of cable).
- COLLISION: the arm or the tool touched the workcell (tray, bin walls, belt frame, fixture, table),
  fingertips on the floor the parts lie on excepted.
- SLIP: the intended part was grasped, then lost during lift, hold, transport or place.
- IK_FAIL: no joint path to the pose was found (the solver did not converge or the path jumps).
- UNREACHABLE: the grasp lies outside the arm's workspace (0.2-0.85 m from the base axis, -0.01-0.6 m
  high).
- TIMEOUT: a phase ran past its time limit, or the arm did not reach its target in time.
- PLACE_FAIL: the part was carried and released, but not where the task wants it (outside the bin, the
  wrong class's bin or nest, not seated in its nest or slot).
- SIM_INVALID: the physics blew up (a non-finite state or a MuJoCo warning), while settling or during
  the attempt.
- CALIBRATION: a failure, under an estimated camera pose, where the estimate moved the lifted grasp by
  more than CALIBRATION_SHIFT_M from where the true camera puts it.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field

import numpy as np

CALIBRATION_SHIFT_M = 0.0015  # a failed grasp moved this far by the camera estimate is a CALIBRATION failure
RISE_M = 0.05  # a lifted part has risen at least this far (the success definition)


class Outcome(enum.Enum):
    """One value per outcome; the module docstring defines each."""

    SUCCESS = "SUCCESS"
    SKIPPED = "SKIPPED"
    WRONG_SKIP = "WRONG_SKIP"
    NO_DETECTION = "NO_DETECTION"
    MISSED = "MISSED"
    CENTER_OFFSET = "CENTER_OFFSET"
    WRONG_PART = "WRONG_PART"
    COLLISION = "COLLISION"
    SLIP = "SLIP"
    IK_FAIL = "IK_FAIL"
    UNREACHABLE = "UNREACHABLE"
    TIMEOUT = "TIMEOUT"
    PLACE_FAIL = "PLACE_FAIL"
    SIM_INVALID = "SIM_INVALID"
    CALIBRATION = "CALIBRATION"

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


class Failure(Exception):
    """An attempt ended with this outcome (raised inside the executor, caught by it)."""

    def __init__(self, outcome: Outcome, reason: str) -> None:
        super().__init__(reason)
        self.outcome, self.reason = outcome, reason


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
    tilt_deg: float | None = None


# ---- the rules ----------------------------------------------------------------------------
def intended_part(candidate, truth) -> int | None:
    """The part a candidate points at: the instance under its centre, else the seen part with the nearest
    grasp centre among those whose visible box, grown by the part's width on every side, holds the
    centre; None where no part is that near (a grasp at the empty floor)."""
    if candidate.instance is not None:
        return candidate.instance
    H, W = truth.seg.shape
    u, v = int(round(candidate.u)), int(round(candidate.v))
    if 0 <= u < W and 0 <= v < H and truth.seg[v, u] >= 0:
        return int(truth.seg[v, u])
    near = [lab for lab in truth.labels if lab.box is not None
            and lab.box[0] - lab.width_px <= candidate.u <= lab.box[2] + lab.width_px
            and lab.box[1] - lab.width_px <= candidate.v <= lab.box[3] + lab.width_px]
    if not near:
        return None
    return min(near, key=lambda lab: np.hypot(*(lab.center_uv - [candidate.u, candidate.v]))).instance


def judge_skip(label, wants) -> tuple[Outcome, str]:
    """The proposer called its best candidate a type the task does not pick.  label: the truth of the part
    it points at (None: no part); wants: the workcell's wants(class_name)."""
    if label is None:
        return Outcome.MISSED, "called a skip type where no part is"
    if wants(label.class_name):
        return Outcome.WRONG_SKIP, f"left a {label.class_name}, which the task picks"
    return Outcome.SKIPPED, f"rightly left a {label.class_name}"


def judge_lift(lifted: list[int], target: int | None, occluders_lifted: int = 0) -> None:
    """After LIFT: raise Failure unless exactly the intended part came up (None: any one part)."""
    if occluders_lifted:
        raise Failure(Outcome.WRONG_PART, f"lifted {occluders_lifted} occluder(s) (label or cable)")
    if not lifted:
        raise Failure(Outcome.SLIP, "part slipped out while lifting")
    if len(lifted) > 1:
        raise Failure(Outcome.WRONG_PART, f"lifted {len(lifted)} parts at once")
    if target is not None and lifted[0] != target:
        raise Failure(Outcome.WRONG_PART, f"lifted part {lifted[0]} instead of part {target}")


def refine_failure(outcome: Outcome, reason: str, label, center_error_mm: float | None,
                   calibration_shift_m: float | None) -> tuple[Outcome, str]:
    """A failure told apart by its cause: CENTER_OFFSET (missed, the centre off the part) and
    CALIBRATION (the camera estimate moved the grasp)."""
    if outcome is Outcome.MISSED and label is not None and center_error_mm is not None \
            and center_error_mm > 500 * label.width_m:
        outcome, reason = Outcome.CENTER_OFFSET, f"proposed centre {center_error_mm:.1f} mm off the part ({reason})"
    if not outcome.is_success and calibration_shift_m is not None and calibration_shift_m > CALIBRATION_SHIFT_M:
        outcome = Outcome.CALIBRATION
        reason = f"the estimated camera pose moved the grasp {1000 * calibration_shift_m:.1f} mm ({reason})"
    return outcome, reason


# ---- the row ------------------------------------------------------------------------------
@dataclass(kw_only=True)
class TrialRow:
    """One judged attempt: the same keys on every path (`to_dict`).

    Distances: px in the image, mm in the world; times: s.  candidate: the executed candidate (u, v px,
    angle rad, width_px, score).  draws: every randomized draw of the scene (light level and direction,
    camera jitter, part colours, sensor seed).  phase_s: simulated seconds per phase.  tilt_deg: the executed
    approach's tilt from straight down, degrees (None: straight down).
    """

    trial: int | None = None
    seed: int | None = None
    scene: str = ""
    proposer: str = ""
    sensor: str = ""
    outcome: str = ""
    success: bool = False
    reason: str = ""
    phase: str | None = None
    n_candidates: int = 0
    skip_called: bool = False
    detect_s: float = 0.0
    wall_s: float = 0.0
    sim_s: float | None = None
    target_instance: int | None = None
    target_type: str | None = None
    target_class: str | None = None
    detected_class: str | None = None
    target_visibility: float | None = None
    center_error_px: float | None = None
    center_error_mm: float | None = None
    candidate: dict | None = None
    jitter_px: list[float] | None = None
    visible_classes: list[str] = field(default_factory=list)
    lifted_instances: list[int] = field(default_factory=list)
    phase_s: dict[str, float] = field(default_factory=dict)
    grip_width_m: float | None = None
    tilt_deg: float | None = None
    calibration: dict | None = None
    draws: dict = field(default_factory=dict)

    def judged(self, outcome: Outcome, reason: str) -> None:
        self.outcome, self.reason, self.success = outcome.value, reason, outcome.is_success

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    WALL_CLOCK = ("detect_s", "wall_s")  # measured times: the only fields that differ between runs of a trial

    @staticmethod
    def comparable(row: dict) -> dict:
        """A row without its wall-clock times: what must be identical on a rerun, resume or other worker count."""
        return {k: v for k, v in row.items() if k not in TrialRow.WALL_CLOCK}
