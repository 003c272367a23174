"""A classical proposer, no learning and no ground truth: depth blobs above the support plane,
PCA axis, a class from the blob's shape, the jaw across the axis.  In a heap (Observation.heap), where
every part touches others, the blobs are split further at depth steps between neighbours
(HEAP_EDGE_STEP_M), a grasp counts as blocked unless its fingertips reach down the part's side
(grasp_blocked), and the highest part comes first.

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
from binpick.detector.classical.support import filled_window, fit_support_plane, height_map
from binpick.detector.footprint import column_tops_many, palm_clearance
from binpick.detector.lifting import LiftConfig
from binpick.detector.order_statistics import median
from binpick.sim.camera import backproject, horizontal_axes
from binpick.sim.catalog import CLASS_NAMES
from binpick.sim.errors import ConfigError
from binpick.sim.observation import Observation
from binpick.sim.poses import DOWN, limit_tilt, tilt_deg
from binpick.sim.robot import JAW_MARGIN_M

FREE_ANGLES = np.linspace(0.0, np.pi, 8, endpoint=False)
FINGER_M = (0.013, 0.017)
FLAT_CLEARANCE_M = -0.002  # a grasp is blocked where a finger column holds something this far above the part's top, m
HEAP_BITE_M = 0.001  # in a heap: the fingertips must reach this far below a washer's top (else halfway down a part)
HEAP_EDGE_STEP_M = 0.0015  # in a heap: a depth step this large between neighbouring pixels separates two parts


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
        heap = getattr(frame, "heap", False)  # nor whether its parts lie heaped: the flat rules
        tall = cv2.dilate((height > self.max_height).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
        fg = (height > self.min_height) & ~tall
        if heap:
            fg &= ~depth_steps(frame.depth, HEAP_EDGE_STEP_M)
        fg = fg.astype(np.uint8)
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
            window = (slice(int(y), int(y + h)), slice(int(x), int(x + w)))
            g = mask_grasp(frame, height, mask, palm=heap, within=window)
            blocked = grasp_blocked(frame, g, g.shape_class == "washer", window, heap)
            # in a heap the highest part first (the least covered); else the largest blob
            score = (0.2 if blocked else 1.0) + (float(median(height[mask])) if heap else 1e-4 * area)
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
    where a mask's highest pixels may be a neighbour's); palm_clearance: how far the palm's underside would
    stay above the highest point under its footprint with the fingertips at that surface (m; < 0: it would
    meet it, e.g. a carrier wall; +inf where not asked for)."""

    u: float
    v: float
    angle: float
    width_px: float
    shape_class: str
    clearance: float
    surface_clearance: float
    palm_clearance: float = float("inf")


TILT_MIN_DEG = 3.0  # a part this close to lying flat is taken straight down


def depth_steps(depth: np.ndarray, step_m: float) -> np.ndarray:
    """(H, W) bool: pixels beside a depth step of more than step_m (m) in their 3x3 neighbourhood, or without a
    reading; on the depth median-filtered 5x5, as lifting reads it."""
    d = cv2.medianBlur(np.ascontiguousarray(depth, np.float32), 5)
    spread = cv2.dilate(d, np.ones((3, 3), np.uint8)) - cv2.erode(d, np.ones((3, 3), np.uint8))
    return (spread > step_m) | ~(d > 0)


def grasp_blocked(frame: Observation, g: MaskGrasp, washer: bool, window, heap: bool) -> bool:
    """Whether a grasp's finger columns (or, in a heap, its palm) would stop the gripper short of the part.

    On a flat support: a column holds something more than -FLAT_CLEARANCE_M above the part's top.  In a `heap`:
    the columns would keep the fingertips (landing on their highest point plus the lift's tip clearance) from
    reaching HEAP_BITE_M below a washer's top, or halfway down any other part (half its width, at the median
    depth of the image `window` (rows, columns) holding it), both from the median surface of the part's mask
    (MaskGrasp.surface_clearance); or the palm would meet something on the way down (a carrier wall:
    MaskGrasp.palm_clearance < 0)."""
    if not heap:
        return g.clearance <= FLAT_CLEARANCE_M
    if washer:
        bite = HEAP_BITE_M
    else:
        depth = frame.depth[window]
        valid = depth[np.isfinite(depth) & (depth > 0)]
        bite = 0.5 * g.width_px * float(median(valid)) / frame.K[0, 0] if valid.size else HEAP_BITE_M
    return g.surface_clearance < bite + LiftConfig().tip_clearance or g.palm_clearance < 0.0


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
    return height_map(frame, fit_support_plane(frame, seed=seed), missing=0.0)


def mask_grasp(frame: Observation, height: np.ndarray, mask: np.ndarray, palm: bool = False,
               within: tuple[slice, slice] | None = None) -> MaskGrasp:
    """Centre, PCA axis, width profile and shape class of a part's (H, W) bool mask (holes that are only missing
    depth filled first); the jaw across the axis (any of FREE_ANGLES for a part with a hole), picked for the most
    finger clearance; with `palm`, the palm's clearance at that jaw too.  within: the image window (rows, columns
    slices) known to hold every pixel of the mask, so that only it is searched (None: the whole image)."""
    sub, window = filled_window(mask, frame.depth, within)  # the mask's box, 1 px wider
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
    elif length > 1.6 * width_px and widths.max() > 1.25 * median(widths):
        cls = "screw"
    else:
        cls = "pin"
    depth_c = float(median(frame.depth[window][sub]))
    centre = backproject(np.array([[u, v]]), np.array([depth_c]), frame.K, frame.T_world_camera)[0]
    heights = height[window][sub]
    part_top_z = centre[2] + float(heights.max() - median(heights))  # centre lies on the median surface
    angles = FREE_ANGLES if has_hole else np.array([(axis + np.pi / 2) % np.pi])
    inner = width_px * depth_c / frame.K[0, 0] / 2 + JAW_MARGIN_M - 0.002
    jaws = horizontal_axes((u, v), angles, depth_c, frame.K, frame.T_world_camera)
    highest = column_tops_many(frame, centre, jaws, inner, inner + FINGER_M[0], FINGER_M[1]).max(axis=1)
    clearances = [float(part_top_z - top) if np.isfinite(top) else 1.0 for top in highest]
    best = int(np.argmax(clearances))  # the first of equals, as the angles are listed
    clearance, angle = clearances[best], angles[best]
    surface_clearance = float(centre[2] - highest[best]) if np.isfinite(highest[best]) else 1.0
    palm_room = palm_clearance(frame, centre, jaws[best], centre[2]) if palm else float("inf")
    return MaskGrasp(u=u, v=v, angle=float(angle), width_px=width_px, shape_class=cls, clearance=clearance,
                     surface_clearance=surface_clearance, palm_clearance=palm_room)
