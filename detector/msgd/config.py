"""MSGD config: anchors, matching thresholds, loss weights and the switches of S4's ablation."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from binpick.sim.errors import ConfigError

MAP_OFFSETS_320 = (8.0, 16.0, 32.0, 64.0, 320.0 / 3.0)  # anchor spacing of the five maps at a 320 input, px


@dataclass(frozen=True, kw_only=True)
class MSGDConfig:
    """n_angles: oriented anchors per group (180 deg / n_angles apart).  a1, r, alpha: anchor sides
    A_i = a1 alpha^log2(x_i / x_1) and r A_i at each grid point (S4 sec. 3.3), x_i the maps'
    spacing at a 320 input.  beta: the angle-regression scale of eq. 2.  t_b, t_g: cover-box IoU
    above which a group is foreground (background classifier) and its nearest-angle anchor a
    positive grasp.  gamma: focal parameter of eqs. 4-5.  lambda_bg, lambda_box: eq. 7's weights.
    background: the background classifier (off: the grasp classifier sees every anchor).
    top_down: the top-down connections between the maps.  rgbd: a depth channel beside RGB.
    width: channels of the truncated ResNet-50 relative to ResNet-50's."""

    n_angles: int = 6
    a1: float = 28.0
    r: float = 1.414
    alpha: float = 2.0
    beta: float = 1.0
    t_b: float = 0.5
    t_g: float = 0.5
    gamma: float = 2.0
    lambda_bg: float = 1.0
    lambda_box: float = 1.0
    background: bool = True
    top_down: bool = True
    rgbd: bool = True
    width: float = 0.25

    def __post_init__(self) -> None:
        if self.n_angles < 1 or self.a1 <= 0 or self.r < 1 or self.alpha <= 0 or self.beta <= 0:
            raise ConfigError("need n_angles >= 1, a1 > 0, r >= 1, alpha > 0 and beta > 0")
        if not (0 < self.t_b < 1 and 0 < self.t_g < 1 and self.gamma >= 0 and 0 < self.width <= 1):
            raise ConfigError("t_b and t_g must be in (0, 1), gamma >= 0 and width in (0, 1]")

    @property
    def name(self) -> str:
        return "msgd"

    @property
    def label(self) -> str:
        off = [n for n, v in (("background classifier", self.background), ("top-down", self.top_down)) if not v]
        return "msgd" + (" RGB" if not self.rgbd else "") + (f" w/o {', '.join(off)}" if off else "")

    @property
    def anchor_sides(self) -> tuple[tuple[float, float], ...]:
        """(A_i, r A_i) px for the five maps."""
        x1 = MAP_OFFSETS_320[0]
        sides = [self.a1 * self.alpha ** math.log2(x / x1) for x in MAP_OFFSETS_320]
        return tuple((a, self.r * a) for a in sides)

    @property
    def unit_angle(self) -> float:
        return math.pi / self.n_angles

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> MSGDConfig:
        return cls(**d)
