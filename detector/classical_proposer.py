"""A classical proposer, no learning and no ground truth: depth blobs above the support plane,
PCA axis, a class from the blob's shape, the jaw across the axis.

Where the cell allows tilted approaches (Observation.max_tilt_deg), each part is approached as its depth
asks (surface_approach).  Class rule: a blob with a hole is a washer; an elongated blob whose widest cross-section
exceeds its median width by 25% (a head) is a screw, otherwise a pin.  Candidates whose
finger columns hold something standing taller than the part (a tray wall, a neighbour)
are ranked last.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from binpick.detector.candidates import GraspCandidate
from binpick.detector.classical.angle import pca_angle_of
from binpick.detector.classical.support import fill_dropout_holes, fit_support_plane, height_map
from binpick.detector.footprint import column_tops_many
from binpick.sim.camera import backproject, horizontal_axis
from binpick.sim.catalog import CLASS_NAMES
from binpick.sim.errors import ConfigError
from binpick.sim.observation import Observation
from binpick.sim.poses import DOWN, limit_tilt, tilt_deg
from binpick.sim.robot import JAW_MARGIN_M

FREE_ANGLES = np.linspace(0.0, np.pi, 8, endpoint=False)
FINGER_M = (0.013, 0.017)
FLAT_CLEARANCE_M = -0.002  # a grasp is blocked where a finger column holds something this far above the part's top, m


class ClassicalProposer:
    name = "classical"

    def __init__(self, *, min_height: float = 0.0007, max_height: float = 0.03, min_area_px: int = 20,
                 seed: int = 0) -> None:
        if not 0 < min_height < max_height:
            raise ConfigError(f"need 0 < min_height < max_height, got {min_height}, {max_height}")
        self.min_height, self.max_height, self.min_area_px, self.seed = min_height, max_height, min_area_px, seed

    def reset(self, seed: int) -> None:
        pass

    def propose(self, frame: Observation) -> list[GraspCandidate]:
        height = support_heights(frame, self.seed)
        max_tilt = getattr(frame, "max_tilt_deg", 0.0)  # a bare Frame (a recorded one) says nothing: top-down
        tall = cv2.dilate((height > self.max_height).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
        fg = ((height > self.min_height) & ~tall).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
        out = []
        for k in range(1, n):
            x, y, w, h, area = stats[k]
            if area < self.min_area_px:
                continue
            mask = labels == k
            touches_tall = (cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0) & tall
            if touches_tall.any():
                continue  # the foot of a tray wall, seen in perspective
            g = mask_grasp(frame, height, mask)
            score = (0.2 if g.clearance <= FLAT_CLEARANCE_M else 1.0) + 1e-4 * area
            approach = surface_approach(frame, mask, g.shape_class == "washer", max_tilt) if max_tilt > 0 else None
            out.append(GraspCandidate(u=g.u, v=g.v, angle=g.angle, width_px=g.width_px, score=score,
                                      class_id=CLASS_NAMES.index(g.shape_class),
                                      box=(int(x), int(y), int(x + w), int(y + h)),
                                      approach=None if approach is None else tuple(float(c) for c in approach)))
        return sorted(out, key=lambda c: -c.score)


@dataclass(frozen=True)
class MaskGrasp:
    """A grasp read off a part's mask: centre (u, v) px, jaw angle rad, width across the jaw px,
    the class the shape rule gives, and the finger clearance (m; < 0: something taller in a finger column)
    from the part's highest point; surface_clearance: the same from the mask's median surface (m: in a heap,
    where a mask's highest pixels may be a neighbour's)."""

    u: float
    v: float
    angle: float
    width_px: float
    shape_class: str
    clearance: float
    surface_clearance: float


TILT_MIN_DEG = 3.0  # a part this close to lying flat is taken straight down


def surface_approach(frame: Observation, mask: np.ndarray, disc: bool, max_tilt_deg: float) -> np.ndarray | None:
    """The approach a part's depth asks for (unit, world; None: straight down), at most max_tilt_deg from
    straight down: the principal axes of its points (lifted from depth) give, for a disc, the normal of its face
    (approached against it) and, for an axial part, its axis (approached square to it, nearest straight down)."""
    vv, uu = np.nonzero(mask)
    z = frame.depth[vv, uu]
    ok = np.isfinite(z) & (z > 0)
    if ok.sum() < 10:
        return None
    pts = backproject(np.column_stack([uu[ok], vv[ok]]).astype(float), z[ok], frame.K, frame.T_world_camera)
    _, _, axes = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)
    if disc:
        approach = axes[2] if axes[2] @ DOWN > 0 else -axes[2]
    else:
        approach = DOWN - (DOWN @ axes[0]) * axes[0]
        approach /= np.linalg.norm(approach)
    return None if tilt_deg(approach) < TILT_MIN_DEG else limit_tilt(approach, max_tilt_deg)


def support_heights(frame: Observation, seed: int = 0) -> np.ndarray:
    """(H, W) height of every pixel above the fitted support plane, m (0 without depth)."""
    return np.nan_to_num(height_map(frame, fit_support_plane(frame, seed=seed)), nan=0.0)


def mask_grasp(frame: Observation, height: np.ndarray, mask: np.ndarray) -> MaskGrasp:
    """Centre, PCA axis, width profile and shape class of a part's mask (holes that are only missing depth
    filled first); the jaw across the axis (any of FREE_ANGLES for a part with a hole), picked for the most
    finger clearance."""
    mask = fill_dropout_holes(mask, frame.depth)
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(mask).view(np.uint8))
    window = (slice(max(y - 1, 0), y + h + 1), slice(max(x - 1, 0), x + w + 1))  # the mask's box, 1 px wider
    sub = mask[window]
    vv, uu = np.nonzero(sub)
    vv, uu = vv + window[0].start, uu + window[1].start  # image px, in the order a full-image scan gives
    u, v = float(uu.mean()), float(vv.mean())
    _, hierarchy = cv2.findContours(sub.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    has_hole = hierarchy is not None and (hierarchy[0][:, 3] >= 0).any()
    axis = pca_angle_of(uu, vv)
    across = np.array([-np.sin(axis), np.cos(axis)])
    along = np.array([np.cos(axis), np.sin(axis)])
    rel = np.column_stack([uu - u, vv - v])
    t, s = rel @ along, rel @ across
    length = t.max() - t.min()
    bins = np.round(t - t.min()).astype(int)
    widest, narrowest = np.full(bins.max() + 1, -np.inf), np.full(bins.max() + 1, np.inf)
    np.maximum.at(widest, bins, s)
    np.minimum.at(narrowest, bins, s)
    filled = np.bincount(bins) > 0
    widths = widest[filled] - narrowest[filled] + 1  # px across the axis, per 1-px step along it
    width_px = float(widths.max())
    if has_hole:
        cls = "washer"
    elif length > 1.6 * width_px and widths.max() > 1.25 * np.median(widths):
        cls = "screw"
    else:
        cls = "pin"
    depth_c = float(np.median(frame.depth[window][sub]))
    centre = backproject(np.array([[u, v]]), np.array([depth_c]), frame.K, frame.T_world_camera)[0]
    heights = height[window][sub]
    part_top_z = centre[2] + float(heights.max() - np.median(heights))  # centre lies on the median surface
    angles = FREE_ANGLES if has_hole else [(axis + np.pi / 2) % np.pi]
    inner = width_px * depth_c / frame.K[0, 0] / 2 + JAW_MARGIN_M - 0.002
    jaws = np.array([horizontal_axis((u, v), a, depth_c, frame.K, frame.T_world_camera) for a in angles])
    highest = column_tops_many(frame, centre, jaws, inner, inner + FINGER_M[0], FINGER_M[1]).max(axis=1)
    clearances = [float(part_top_z - top) if np.isfinite(top) else 1.0 for top in highest]
    best = int(np.argmax(clearances))  # the first of equals, as the angles are listed
    clearance, angle = clearances[best], angles[best]
    surface_clearance = float(centre[2] - highest[best]) if np.isfinite(highest[best]) else 1.0
    return MaskGrasp(u=u, v=v, angle=float(angle), width_px=width_px, shape_class=cls, clearance=clearance,
                     surface_clearance=surface_clearance)
