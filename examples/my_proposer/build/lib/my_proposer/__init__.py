"""A proposer that sees depth only: the parts standing above the floor, topmost first, the jaw closing
across each blob's narrow side.  About the smallest useful binpick plugin (docs/proposer-api.md)."""

from __future__ import annotations

import cv2
import numpy as np

from binpick.detector.candidates import GraspCandidate
from binpick.sim.observation import Observation


class DepthTopProposer:
    """min_height_m, max_height_m: a part's top stands this far above the floor (taller: a wall, skipped).
    min_area_px: smaller blobs are noise.  margin_px: added to the blob's width for the jaw."""

    name = "depth-top"
    tools = ("fingers",)

    def __init__(self, min_height_m: float = 0.001, max_height_m: float = 0.015, min_area_px: int = 20,
                 margin_px: float = 4.0) -> None:
        if not 0 < min_height_m < max_height_m:
            raise ValueError(f"need 0 < min_height_m < max_height_m, got {min_height_m}, {max_height_m}")
        self.min_height_m, self.max_height_m = min_height_m, max_height_m
        self.min_area_px, self.margin_px = min_area_px, margin_px

    def propose(self, observation: Observation) -> list[GraspCandidate]:
        height = self.heights(observation)
        tall = cv2.dilate((height > self.max_height_m).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
        parts = ((height > self.min_height_m) & ~tall).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(parts, connectivity=8)
        candidates = []
        for k in range(1, n):
            if stats[k, cv2.CC_STAT_AREA] < self.min_area_px:
                continue
            blob = labels == k
            v, u = np.nonzero(blob)
            corners = cv2.boxPoints(cv2.minAreaRect(np.stack([u, v], axis=1).astype(np.float32)))
            edges = [corners[1] - corners[0], corners[2] - corners[1]]
            narrow = min(edges, key=np.linalg.norm)  # the jaw closes across the blob's narrow side
            candidates.append(GraspCandidate(
                u=float(u.mean()), v=float(v.mean()), angle=float(np.arctan2(narrow[1], narrow[0])),
                width_px=float(np.linalg.norm(narrow)) + self.margin_px, score=float(height[blob].max()),
                box=(float(u.min()), float(v.min()), float(u.max() + 1), float(v.max() + 1))))
        return candidates  # binpick ranks them by score: the topmost part first

    @staticmethod
    def heights(observation: Observation) -> np.ndarray:
        """(H, W) height of every pixel above the floor, m (0 where the sensor gave no depth).  The floor:
        the most common world height in the image's central half (the tray's floor; around it lies the
        table, lower), in 1 mm bins."""
        depth = observation.depth
        h, w = depth.shape
        u, v = np.meshgrid(np.arange(w), np.arange(h))
        rays = np.linalg.inv(observation.K) @ np.stack([u.ravel(), v.ravel(), np.ones(h * w)])
        points = observation.T_world_camera[:3, :3] @ (rays * depth.ravel()) + observation.T_world_camera[:3, 3:]
        z = points[2].reshape(h, w)
        valid = depth > 0
        centre = z[h // 4:3 * h // 4, w // 4:3 * w // 4][valid[h // 4:3 * h // 4, w // 4:3 * w // 4]]
        counts, edges = np.histogram(centre, bins=np.arange(centre.min(), centre.max() + 0.002, 0.001))
        floor = edges[np.argmax(counts)]
        return np.where(valid, z - floor, 0.0)
