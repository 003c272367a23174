"""Detection classes: the class id is the index in CLASS_NAMES.

The first three are the classes the shipped S0-family weights were trained on; new
classes are appended, never reordered.
"""

from __future__ import annotations

from binpick.sim.errors import ConfigError

BIT_TYPES: tuple[str, ...] = ("PH2", "PH2L", "PH3", "PH3L", "CIC8", "CIC10", "1s", "2s", "3s", "7s", "PH1s", "PH2s")
BIT_PICK: frozenset[str] = frozenset(BIT_TYPES[:6])  # S3: six picking targets, six to skip
HOUSEHOLD_TYPES: tuple[str, ...] = ("tissue_pack", "cup", "stick", "glue_tube", "cream_jar", "cola_can")
CLASS_NAMES: tuple[str, ...] = (
    "screw", "washer", "pin", "spring_clip", "ring_terminal", "fork_terminal", "l_bracket", "gear_sleeve",
    "connector", *(f"bit_{b}" for b in BIT_TYPES), *HOUSEHOLD_TYPES, "wash_bag",
)


def class_id(class_name: str) -> int:
    """Index of a class in CLASS_NAMES; the error names the valid classes."""
    try:
        return CLASS_NAMES.index(class_name)
    except ValueError:
        raise ConfigError(f"unknown class {class_name!r}; valid: {', '.join(CLASS_NAMES)}") from None
