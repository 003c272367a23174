"""What a proposer returns (image space) and what the executor takes (world space)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from binpick.sim.errors import ConfigError
from binpick.sim.poses import MAX_TILT_DEG, tilt_deg

TOOLS = ("fingers", "suction")
DETECTION_FLOOR = 0.001  # detections for mAP: every box scored above this ...
MAX_DETECTIONS = 300  # ... at most this many per image (as COCO-style evaluations of YOLO detectors take them)


@dataclass(frozen=True, kw_only=True)
class Detection:
    """A detector's box before any grasp stage filters it, for mAP.  box: (x0, y0, x1, y1) px, unrounded.
    score: its confidence.  class_id: global class id."""

    box: tuple[float, float, float, float]
    score: float
    class_id: int


@dataclass(frozen=True, kw_only=True)
class GraspCandidate:
    """A grasp in image space.

    u, v: grasp centre, px.  angle: jaw axis in the image from +u towards +v, rad.
    width_px: jaw opening that touches the part, px.  score: higher is better.
    class_id: predicted class.  box: (x0, y0, x1, y1) px or None.
    boundary_quality: [0, 1] confidence of the part's outline (S0's boundary reliability).
    confidence: the detector's own confidence in the box where it differs from the grasp score
        (detection metrics rank by it); None = the score.
    instance: ground-truth instance, only the oracle knows it (None otherwise).
    depth_m: the camera depth of the grasp centre as the proposer measured it (S1's repaired
        depth), m; None: the lifting reads it off the frame.
    rect: (4, 2) corners of the predicted grasp rectangle px (S4), first edge along the jaw; None
        for proposers that predict none (evaluation then draws the rectangle the executor performs).
    approach: (3,) world direction the fingers come in along (tool z, towards the part), at most
        MAX_TILT_DEG from straight down; None: straight down.  The jaw is `angle`'s horizontal axis made
        orthogonal to it.
    """

    u: float
    v: float
    angle: float
    width_px: float
    score: float
    class_id: int = -1
    box: tuple[float, float, float, float] | None = None
    boundary_quality: float = 1.0
    confidence: float | None = None
    instance: int | None = None
    depth_m: float | None = None
    rect: np.ndarray | None = field(default=None, repr=False, compare=False)
    mask: np.ndarray | None = field(default=None, repr=False, compare=False)
    approach: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.approach is not None:
            a = np.asarray(self.approach, dtype=float)
            if a.shape != (3,) or not np.all(np.isfinite(a)) or not np.linalg.norm(a) > 0:
                raise ConfigError(f"grasp candidate approach must be a finite non-zero (3,) direction, got "
                                  f"{self.approach}")
            tilt = tilt_deg(a)
            if tilt > MAX_TILT_DEG + 1e-6:
                raise ConfigError(f"grasp candidate approach is {tilt:.1f} degrees from straight down; at most "
                                  f"{MAX_TILT_DEG:g}")
        if not (np.isfinite(self.u) and np.isfinite(self.v) and np.isfinite(self.angle)):
            raise ConfigError(f"grasp candidate has a non-finite centre or angle: {self.u}, {self.v}, {self.angle}")
        if not self.width_px > 0:
            raise ConfigError(f"grasp candidate width_px must be > 0, got {self.width_px}")
        if not np.isfinite(self.score):
            raise ConfigError(f"grasp candidate score must be finite, got {self.score}")


@dataclass(frozen=True, kw_only=True)
class GraspPose:
    """A grasp in world space.

    T_world_grasp: (4, 4) tool-centre-point pose at the grasp (tool z = approach
    direction, tool x = jaw axis).  width_m: part width across the jaw, m.
    tool: "fingers" or "suction".  pivot: (3,) world point on the part the approach passes through (a tilted
    grasp's centre, m); an executor that turns the approach turns it about this point, keeping the fingertips'
    depth along it.  None: straight down (the position stays).
    """

    T_world_grasp: np.ndarray
    width_m: float
    tool: str = "fingers"
    pivot: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.tool not in TOOLS:
            raise ConfigError(f"tool {self.tool!r} is not one of {TOOLS}")
        if self.T_world_grasp.shape != (4, 4) or not np.all(np.isfinite(self.T_world_grasp)):
            raise ConfigError("T_world_grasp must be a finite (4, 4) matrix")
