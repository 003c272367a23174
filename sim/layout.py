"""Where a scene's parts go: their types, footprint positions, yaws and heights, drawn from the scene's
generator (apart, piled under the workcell's pile height, or poured from a hopper into a heap)."""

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
    if cell.pours:
        return _pour_layout(cfg, cell, rng)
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

def _draw_types(cfg: SceneConfig, rng: np.random.Generator) -> list[PartType]:
    if cfg.one_type:
        return [part_type(cfg.part_types[int(rng.integers(0, len(cfg.part_types)))])] * cfg.parts
    return [part_type(cfg.part_types[i]) for i in rng.integers(0, len(cfg.part_types), size=cfg.parts)]


POUR_TRIES = 4  # drawn spots per poured part: it settles into the lowest (a compact mound, not a tower)


def _pour_layout(cfg: SceneConfig, cell, rng: np.random.Generator) -> list[tuple[PartType, np.ndarray, float, float]]:
    """Parts falling from the hopper, one after another: each at the lowest of POUR_TRIES spots drawn about the
    hopper's centre (normal, sigma half the hopper, kept inside it), its bounding sphere resting on those below
    it with a gap (random sequential deposition: no grid).  The 4th entry is the lowest point of the part's
    bounding sphere; Scene draws its orientation."""
    from binpick.sim.cells.heap import POUR_BOTTOM_M, POUR_GAP

    types = _draw_types(cfg, rng)
    centre, half = cell.hopper()
    floor = cell.floor_z + POUR_BOTTOM_M
    placed_xy, placed_z, placed_r = np.zeros((len(types), 2)), np.zeros(len(types)), np.zeros(len(types))
    out = []
    for i, pt in enumerate(types):
        r = pt.bounding_radius
        spots = np.clip(centre + rng.normal(0.0, 0.5, (POUR_TRIES, 2)) * half, centre - half + r, centre + half - r)
        d2 = ((spots[:, None, :] - placed_xy[None, :i]) ** 2).sum(axis=2)  # (tries, i)
        reach = (r + placed_r[:i] + POUR_GAP) ** 2
        over = np.where(d2 < reach, placed_z[:i] + np.sqrt(np.maximum(reach - d2, 0.0)), floor + r)
        heights = np.maximum(over.max(axis=1, initial=floor + r), floor + r)  # sphere centre z per spot
        k = int(np.argmin(heights))
        placed_xy[i], placed_z[i], placed_r[i] = spots[k], heights[k], r
        out.append((pt, spots[k].copy(), float(rng.uniform(-np.pi, np.pi)), float(heights[k] - r)))
    return out


def _draw_layout(cfg: SceneConfig, cell, rng: np.random.Generator) -> list[tuple[PartType, np.ndarray, float, float]]:
    types = _draw_types(cfg, rng)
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
