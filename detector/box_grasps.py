"""binpick's depth grasp stage for detector boxes: what turns any detector's boxes into grasps (the YOLO
family's default stage; outside detectors call it too, e.g. examples/ultralytics_proposer)."""

from __future__ import annotations

import cv2
import numpy as np

from binpick.detector.candidates import GraspCandidate
from binpick.detector.classical_proposer import (
    HEAP_EDGE_STEP_M,
    depth_steps,
    grasp_blocked,
    mask_grasp,
    support_heights,
)
from binpick.detector.order_statistics import quantile
from binpick.sim.classes import CLASS_NAMES
from binpick.sim.observation import Observation

MIN_PART_HEIGHT = 0.0007  # m above the support plane
BLOCKED_FACTOR = 0.2  # the score of a grasp whose finger columns would hold the fingertips too high
SLEEVE_CLASSES = ("ring_terminal", "fork_terminal")  # gripped by their crimp sleeve, the tallest part of them
SLEEVE_SHARE = 0.3  # a sleeve: the highest 30% of its part's blob


def box_grasps(frame: Observation, boxes, scores, classes, centres=None, reliability=None,
               sleeves: bool = False) -> list[GraspCandidate]:
    """One grasp per box: the largest blob standing above the support plane (from depth) inside the box,
    the jaw across its principal axis at its centre, opened to its width.

    boxes: (N, 4) x0, y0, x1, y1 px.  scores: (N,) confidences.  classes: (N,) class ids of
    binpick.sim.catalog.CLASS_NAMES.  centres: (N, 2) px grasp centres to use instead of the blob's (S0's
    learned centre), or None.  reliability: (N,) boundary quality in [0, 1], or None.  sleeves: a box of a
    SLEEVE_CLASSES class is gripped by its sleeve (sleeve_mask; `centres` do not apply to it).  A grasp whose finger
    columns hold something taller than the part scores a fifth (in a heap: anything that would keep the
    fingertips from reaching down the part's side, classical_proposer.grasp_blocked); boxes without a blob give none.
    Returns the candidates, highest score first."""
    height = support_heights(frame)
    heap = getattr(frame, "heap", False)  # a bare Frame (a recorded one) does not say: not a heap
    fg = height > MIN_PART_HEIGHT
    if heap:  # touching parts: the box's blob ends at the depth steps between them
        fg &= ~depth_steps(frame.depth, HEAP_EDGE_STEP_M)
    out = []
    for k, (box, score, cls) in enumerate(zip(boxes, scores, classes, strict=True)):
        x0, y0, x1, y1 = (int(round(b)) for b in box)
        window = (slice(max(y0, 0), y1), slice(max(x0, 0), x1))
        inside = fg[window]
        if not inside.any():
            continue
        n, labels, stats, _ = cv2.connectedComponentsWithStats(inside.astype(np.uint8), connectivity=8)
        largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[largest, cv2.CC_STAT_AREA] < 3:
            continue
        class_name = CLASS_NAMES[int(cls)]
        sleeve = sleeves and class_name in SLEEVE_CLASSES
        mask = np.zeros_like(fg)
        mask[window] = sleeve_mask(height[window], labels == largest) if sleeve else labels == largest
        g = mask_grasp(frame, height, mask, palm=heap, within=window)
        u, v = (float(centres[k][0]), float(centres[k][1])) if centres is not None and not sleeve else (g.u, g.v)
        washer = g.shape_class == "washer" or class_name == "washer"
        blocked = grasp_blocked(frame, g, washer, window, heap)
        out.append(GraspCandidate(u=u, v=v, angle=g.angle, width_px=g.width_px,
                                  score=float(score) * (BLOCKED_FACTOR if blocked else 1.0),
                                  confidence=float(score),
                                  boundary_quality=float(reliability[k]) if reliability is not None else 1.0,
                                  class_id=int(cls), box=tuple(float(b) for b in box)))
    return sorted(out, key=lambda c: -c.score)


def sleeve_mask(height: np.ndarray, blob: np.ndarray) -> np.ndarray:
    """A terminal's crimp sleeve, which stands above its flat ring or fork: the highest SLEEVE_SHARE of its (h, w)
    bool `blob`'s pixels, by their (h, w) height above the support (m).  The mask stage grips it as a part of its
    own: centred on it, the jaw across its axis, opened to its width."""
    return blob & (height >= quantile(height[blob], 100 * (1 - SLEEVE_SHARE)))
