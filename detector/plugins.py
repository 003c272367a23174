"""Proposers from outside binpick: a `MODULE:FACTORY` path, or a name an installed package registers in the
entry-point group `binpick.proposers` (docs/proposer-api.md).

Only names travel to worker processes; each worker imports the plugin itself (spawn-safe: the caller's
script never runs again)."""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass
from importlib.metadata import entry_points

from binpick.sim.errors import ConfigError

ENTRY_POINT_GROUP = "binpick.proposers"
_TARGET = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


def is_target(name: str) -> bool:
    """Whether a proposer name is a `MODULE:FACTORY` path (any name with a colon is taken for one)."""
    return ":" in name


def load_target(target: str, what: str | None = None):
    """The callable `MODULE:FACTORY` names (FACTORY may be dotted: `module:Class.create`).

    what: how errors name it (default: `proposer plugin TARGET`).  Raises ConfigError naming what is wrong."""
    what = what or f"proposer plugin {target!r}"
    if not _TARGET.match(target):
        raise ConfigError(f"{what}: not a MODULE:FACTORY path (e.g. my_package.grasping:MyProposer)")
    module_name, _, attribute = target.partition(":")
    try:
        obj = importlib.import_module(module_name)
    except Exception as e:  # ModuleNotFoundError, or the plugin's own import failing
        raise ConfigError(f"{what}: module {module_name} does not import ({type(e).__name__}: {e})") from None
    for part in attribute.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ConfigError(f"{what}: module {module_name} has no attribute {attribute}") from None
    if not callable(obj):
        raise ConfigError(f"{what}: {attribute} is a {type(obj).__name__}, not a callable factory")
    return obj


@dataclass(frozen=True)
class EntryPointProposer:
    """A proposer an installed package registers: name, its MODULE:FACTORY, and the distribution's name
    and version."""

    name: str
    target: str
    distribution: str


def entry_point_proposers() -> dict[str, EntryPointProposer]:
    """Every proposer registered in the `binpick.proposers` entry-point group, by name."""
    found = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        dist = f"{ep.dist.name} {ep.dist.version}" if ep.dist is not None else "unknown distribution"
        found.setdefault(ep.name, EntryPointProposer(ep.name, ep.value, dist))
    return found
