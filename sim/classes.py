"""Detection classes: the class id is the index in CLASS_NAMES.

The first three are the classes the shipped S0-family weights were trained on; new
classes are appended, never reordered.  The classes of a parts file (`--parts FILE`) are appended
after the built-in ones when it is loaded, in the file's order (register_class).
"""

from __future__ import annotations

import re

from binpick.sim.errors import ConfigError

BIT_TYPES: tuple[str, ...] = ("PH2", "PH2L", "PH3", "PH3L", "CIC8", "CIC10", "1s", "2s", "3s", "7s", "PH1s", "PH2s")
BIT_PICK: frozenset[str] = frozenset(BIT_TYPES[:6])  # S3: six picking targets, six to skip
HOUSEHOLD_TYPES: tuple[str, ...] = ("tissue_pack", "cup", "stick", "glue_tube", "cream_jar", "cola_can")
BUILTIN_CLASS_NAMES: tuple[str, ...] = (
    "screw", "washer", "pin", "spring_clip", "ring_terminal", "fork_terminal", "l_bracket", "gear_sleeve",
    "connector", *(f"bit_{b}" for b in BIT_TYPES), *HOUSEHOLD_TYPES, "wash_bag",
)
CLASS_NAMES: list[str] = list(BUILTIN_CLASS_NAMES)
"""Every class this process knows: the built-in ones, then those parts files registered (one list, shared
by every module that imports it)."""
_CLASS_NAME = re.compile(r"^[a-z][a-z0-9_]{0,39}$")


def register_class(class_name: str) -> int:
    """The id of a class, appended to CLASS_NAMES where it is new; the error says what a name may be."""
    if class_name in CLASS_NAMES:
        return CLASS_NAMES.index(class_name)
    if not _CLASS_NAME.match(class_name):
        raise ConfigError(f"class name {class_name!r} must be 1-40 lowercase letters, digits or '_', starting with "
                          "a letter")
    CLASS_NAMES.append(class_name)
    return len(CLASS_NAMES) - 1


def class_id(class_name: str) -> int:
    """Index of a class in CLASS_NAMES; the error names the valid classes."""
    try:
        return CLASS_NAMES.index(class_name)
    except ValueError:
        raise ConfigError(f"unknown class {class_name!r}; valid: {', '.join(CLASS_NAMES)}") from None
