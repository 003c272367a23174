"""Workcells: the fixed surroundings a scene's parts lie in and go to (tray, conveyor, fixture, table, drum, heap)."""

from __future__ import annotations

from binpick.sim.cells.base import PlaceTarget, Workcell
from binpick.sim.cells.conveyor import BitsConveyor, SortingConveyor
from binpick.sim.cells.drum import DrumCell
from binpick.sim.cells.fixture import FixtureCell
from binpick.sim.cells.heap import HeapCell
from binpick.sim.cells.table import HouseholdTable
from binpick.sim.cells.tray import TrayCell
from binpick.sim.errors import ConfigError

WORKCELLS: dict[str, type[Workcell]] = {
    "tray": TrayCell, "conveyor": SortingConveyor, "bits": BitsConveyor, "fixture": FixtureCell,
    "table": HouseholdTable, "drum": DrumCell, "heap": HeapCell,
}

__all__ = ["WORKCELLS", "PlaceTarget", "Workcell", "make_workcell"]


def make_workcell(config) -> Workcell:
    """The workcell named by `config.workcell`; the error names the valid ones."""
    try:
        return WORKCELLS[config.workcell](config)
    except KeyError:
        raise ConfigError(f"unknown workcell {config.workcell!r}; valid: {', '.join(WORKCELLS)}") from None
