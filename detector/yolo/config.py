"""Model configs: the variant and scale are fields, never guessed from a file name."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from binpick.sim.errors import ConfigError

VARIANTS = ("yolov8", "yolov8-p2", "soe-yolov8", "csam-yolov8", "yolox", "yolox-shrink")
SCALES = {"n": (0.33, 0.25), "s": (0.33, 0.50)}  # depth, width multipliers
MAX_CHANNELS = 1024
MAX_INPUT_PX = 4096  # the largest network input side, px


@dataclass(frozen=True, kw_only=True)
class SOEConfig:
    """The small-object enhancements of S0, each switchable for the ablation.

    p2: the stride-4 detection branch (off: the enhancement acts on P3 and heads stay on P3-P5).
    fusion: receptive-field balanced fusion of P2-P5 into the finest map (eq. 5).
    boundary_attention: Sobel-gradient boundary gate R_b = R (1 + lambda_b B) (eqs. 6-7).
    scale_calibration: channel calibration C_s (eq. 8).
    reliability_head: the boundary-reliability output e_i (eq. 9), its loss L_bd and the
        rejection of candidates below `min_boundary_reliability`.
    grasp_refinement: the grasp-centre correction (eq. 11) and its loss L_grasp.
    scale_aware_assign: S = p^a IoU^b (1 + mu z)(1 + nu B) (eq. 10) and the small-object
        weight (1 + lambda_1 z) of the box terms (L_small).
    consistency: L_cons (eq. 13) on consecutive frames, where the training data has sequences.
    kappa: 1/px, the motion relaxation exp(-kappa |m_t|) of L_cons.
    lambda_small, lambda_bd, lambda_grasp, lambda_cons: lambda_1-4 of S0's loss (eq. 12), the weights of L_small,
        L_bd, L_grasp and L_cons (S0 gives no values; training only: a network reads none of them).
    """

    p2: bool = True
    fusion: bool = True
    boundary_attention: bool = True
    scale_calibration: bool = True
    reliability_head: bool = True
    grasp_refinement: bool = True
    scale_aware_assign: bool = True
    consistency: bool = True
    lambda_b: float = 0.35
    mu: float = 0.45
    nu: float = 0.30
    kappa: float = 0.05
    min_boundary_reliability: float = 0.42
    lambda_small: float = 1.0
    lambda_bd: float = 0.5
    lambda_grasp: float = 1.0
    lambda_cons: float = 0.5

    def __post_init__(self) -> None:
        if self.scale_aware_assign and not self.reliability_head:
            raise ConfigError("scale_aware_assign reads the boundary reliability: it needs reliability_head")
        weights = (self.lambda_b, self.mu, self.nu, self.kappa, self.lambda_small, self.lambda_bd, self.lambda_grasp,
                   self.lambda_cons)
        if not (all(0 <= w < float("inf") for w in weights) and 0 <= self.min_boundary_reliability < 1):
            raise ConfigError("lambda_b, mu, nu, kappa and lambda_small/bd/grasp/cons must be finite and >= 0, "
                              "min_boundary_reliability in [0, 1)")


@dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """variant: "yolov8" (heads on P3-P5), "yolov8-p2" (an extra stride-4 head),
    "soe-yolov8" (S0: the P2 head with the enhancements of `soe`), "csam-yolov8" (S3: YOLOv8 with
    channel-then-spatial attention on P3 before the head), "yolox" or "yolox-shrink" (S1: a YOLOX
    decoupled head with objectness, the plain or the shrinking box decode).  scale: "n" or "s".
    num_classes: detected classes.  class_ids: the global class id (sim.classes) of each
    output class, in order (default 0 .. num_classes - 1).  reg_max: DFL bins per box side.
    light_p2_head: the stride-4 head's towers are as wide as the P2 map (32 channels at n)
        instead of YOLOv8's 64 for every level: a 160x120 map makes the head's width its cost.
    input_size: (W, H) px, multiples of 32: every frame is resized to it before the network (stretched, as
        Darknet's YOLOv4 takes S3's 1920x1080 frames at 416x416) and the boxes are mapped back to the frame;
        None: the network sees the frame at its own resolution (padded to multiples of 32)."""

    variant: str = "yolov8"
    scale: str = "n"
    num_classes: int = 3
    class_ids: tuple[int, ...] | None = None
    reg_max: int = 16
    light_p2_head: bool = True
    soe: SOEConfig | None = None
    input_size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.input_size is not None:
            size = tuple(self.input_size) if isinstance(self.input_size, (tuple, list)) else ()
            if len(size) != 2 or not all(isinstance(n, int) and not isinstance(n, bool) and 32 <= n <= MAX_INPUT_PX
                                         and n % 32 == 0 for n in size):
                raise ConfigError(f"input_size must be (W, H), each a multiple of 32 in 32-{MAX_INPUT_PX} px, "
                                  f"got {self.input_size}")
            object.__setattr__(self, "input_size", size)
        if self.variant not in VARIANTS:
            raise ConfigError(f"unknown variant {self.variant!r}; valid: {', '.join(VARIANTS)}")
        if self.scale not in SCALES:
            raise ConfigError(f"unknown scale {self.scale!r}; valid: {', '.join(SCALES)}")
        if self.num_classes < 1 or self.reg_max < 2:
            raise ConfigError("num_classes must be >= 1 and reg_max >= 2")
        if self.class_ids is None:
            object.__setattr__(self, "class_ids", tuple(range(self.num_classes)))
        object.__setattr__(self, "class_ids", tuple(int(c) for c in self.class_ids))
        if len(self.class_ids) != self.num_classes or len(set(self.class_ids)) != self.num_classes:
            raise ConfigError(f"class_ids must name {self.num_classes} distinct classes, got {self.class_ids}")
        if self.variant == "soe-yolov8" and self.soe is None:
            object.__setattr__(self, "soe", SOEConfig())
        if self.variant != "soe-yolov8" and self.soe is not None:
            raise ConfigError(f"soe options belong to the soe-yolov8 variant, not {self.variant}")

    @property
    def name(self) -> str:
        return f"{self.variant}-{self.scale}"

    @property
    def label(self) -> str:
        """The name, plus the S0 modules switched off and the numeric options set away from their defaults, so
        that two trainings' rows read apart: "soe-yolov8-n w/o fusion, p2", "soe-yolov8-n lambda_grasp=10",
        "soe-yolov8-n w/o fusion; lambda_grasp=3"."""
        if self.soe is None:
            return self.name
        fields = dataclasses.fields(SOEConfig)
        off = [f.name for f in fields if f.type in (bool, "bool") and not getattr(self.soe, f.name)]
        moved = [f"{f.name}={getattr(self.soe, f.name):g}" for f in fields
                 if f.type in (float, "float") and getattr(self.soe, f.name) != f.default]
        parts = ([f"w/o {', '.join(off)}"] if off else []) + ([", ".join(moved)] if moved else [])
        return f"{self.name} {'; '.join(parts)}" if parts else self.name

    @property
    def has_p2(self) -> bool:
        return self.variant == "yolov8-p2" or (self.soe is not None and self.soe.p2)

    @property
    def strides(self) -> tuple[int, ...]:
        return (4, 8, 16, 32) if self.has_p2 else (8, 16, 32)

    @property
    def yolox_head(self) -> bool:
        return self.variant.startswith("yolox")

    @property
    def box_decode(self) -> str:
        """YOLOX heads: "shrink" (S1 eqs. 1-4) or "plain"."""
        return "shrink" if self.variant == "yolox-shrink" else "plain"

    @property
    def csam(self) -> bool:
        return self.variant == "csam-yolov8"

    @property
    def reliability_head(self) -> bool:
        return self.soe is not None and self.soe.reliability_head

    @property
    def grasp_refinement(self) -> bool:
        return self.soe is not None and self.soe.grasp_refinement

    @property
    def aux_channels(self) -> int:
        """Extra head outputs: the boundary-reliability logit, then the grasp correction (du, dv)."""
        return int(self.reliability_head) + 2 * int(self.grasp_refinement)

    def channels(self, c: int) -> int:
        """Width-scaled channel count (multiple of 8)."""
        w = SCALES[self.scale][1]
        return int(max(8, round(min(c, MAX_CHANNELS) * w / 8) * 8))

    def depth(self, n: int) -> int:
        return max(1, round(n * SCALES[self.scale][0]))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        if d["input_size"] is None:  # weights files written before the field existed read back equal
            del d["input_size"]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ModelConfig:
        """The config a weights file records; every field it names must be there (no variant is guessed)."""
        d = dict(d)
        missing = [f for f in ("variant", "scale") if f not in d]
        if missing:
            raise ConfigError(f"the model config names no {' and no '.join(missing)}")
        if d.get("soe") is not None:
            d["soe"] = SOEConfig(**d["soe"])
        if d.get("input_size") is not None:
            d["input_size"] = tuple(d["input_size"])
        return cls(**d)

    @classmethod
    def from_name(cls, name: str, **kw) -> ModelConfig:
        """"yolov8-n" -> variant yolov8, scale n (the name is parsed, never a file name)."""
        variant, _, scale = name.rpartition("-")
        if variant not in VARIANTS or scale not in SCALES:
            valid = ", ".join(f"{v}-{s}" for v in VARIANTS for s in SCALES)
            raise ConfigError(f"unknown model {name!r}; valid: {valid}, msgd")
        return cls(variant=variant, scale=scale, **kw)
