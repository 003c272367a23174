"""Where a scene's parts go: their types, footprint positions, yaws and heights, drawn from the scene's
generator (apart, or piled under the workcell's pile height)."""

from __future__ import annotations

import numpy as np

from binpick.sim.catalog import part_type
from binpick.sim.config import SceneConfig
from binpick.sim.errors import ConfigError
from binpick.sim.parts import PartType

PART_GAP = 0.006  # m, least clearance between parts' footprints at placement (apart, not piled)
PLACEMENT_TRIES = 2000  # rejection-sampling draws per part


def sample_layout(cfg: SceneConfig, cell, rng: np.random.Generator, tries: int = 8) -> list[tuple[PartType, np.ndarray,
                                                                                                 float, float]]:
    """(type, footprint centre xy, yaw, bottom z) of every part, drawn from rng; an unlucky draw of
    large types is drawn again (up to `tries` times) before the parts are said not to fit.  cell: the
    config's workcell (sim.cells.make_workcell)."""
    smallest = min(part_type(n).footprint_radius + PART_GAP / 2 for n in cfg.part_types)
    if not cfg.pile and cfg.parts * np.pi * smallest**2 > 4 * cell.pick_half.prod():
        raise ConfigError(f"{cfg.parts} parts cannot fit in the {cfg.workcell} pick area "
                          f"({2 * cell.pick_half[0]:.2f} x {2 * cell.pick_half[1]:.2f} m) even if all were the "
                          "smallest type; use fewer parts or a larger tray_size")
    for attempt in range(tries):
        try:
            return _draw_layout(cfg, cell, rng)
        except ConfigError:  # an unlucky draw: this one did not fit
            if attempt == tries - 1:
                raise
    raise AssertionError("unreachable")

def _draw_layout(cfg: SceneConfig, cell, rng: np.random.Generator) -> list[tuple[PartType, np.ndarray, float, float]]:
    types = [part_type(cfg.part_types[i]) for i in rng.integers(0, len(cfg.part_types), size=cfg.parts)]
    half = cell.pick_half * (0.7 if cfg.pile else 1.0)
    placed: list[tuple[PartType, np.ndarray, float, float]] = []
    for pt in types:
        r = pt.footprint_radius
        lo, hi = cell.pick_centre - half + r + 0.004, cell.pick_centre + half - r - 0.004
        if np.any(lo > hi):
            raise ConfigError(f"part type {pt.name} ({2 * r * 1000:.0f} mm across) does not fit the "
                              f"{cfg.workcell} pick area; use a larger tray_size")
        lowest = None  # piled: the lowest spot seen, taken if none stays under the cell's pile height
        for _ in range(PLACEMENT_TRIES):
            xy = rng.uniform(lo, hi)
            if not cell.holds(xy, r):
                continue
            near = [(o, q, z) for o, q, _, z in placed if np.linalg.norm(xy - q) < r + o.footprint_radius]
            if cfg.pile:
                bottom = max([z + o.height for o, _, z in near], default=cell.floor_z) + 0.002
                if bottom - cell.floor_z > cell.max_pile_height:
                    lowest = (xy, bottom) if lowest is None or bottom < lowest[1] else lowest
                    continue
                placed.append((pt, xy, float(rng.uniform(-np.pi, np.pi)), bottom))
                break
            if all(np.linalg.norm(xy - q) >= r + o.footprint_radius + PART_GAP for o, q, _, _ in placed):
                placed.append((pt, xy, float(rng.uniform(-np.pi, np.pi)), cell.floor_z))  # drop drawn in build
                break
        else:
            if lowest is not None:
                placed.append((pt, lowest[0], float(rng.uniform(-np.pi, np.pi)), lowest[1]))
                continue
            raise ConfigError(f"{cfg.parts} parts do not fit in the {cfg.workcell} pick area "
                              f"({2 * cell.pick_half[0]:.2f} x {2 * cell.pick_half[1]:.2f} m); use fewer parts "
                              "or a larger tray_size")
    return placed
