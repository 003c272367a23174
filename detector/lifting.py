"""Lift an image-space grasp to a world-space TCP pose using only the depth image.

The fingertips go as deep as the part allows: down to the highest surface under the
two finger footprints (plus a clearance), but no deeper than `max_grasp_depth` below
the part's top surface.  Nothing here reads ground truth.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from binpick.detector.candidates import GraspCandidate, GraspPose
from binpick.detector.classical.suction import suction_pose
from binpick.detector.footprint import column_tops
from binpick.sim.camera import backproject, horizontal_axis
from binpick.sim.errors import ConfigError, NoDepthError
from binpick.sim.observation import Observation
from binpick.sim.poses import limit_tilt, tilt_deg, tool_down_pose, tool_pose
from binpick.sim.robot import JAW_MARGIN_M, PAD_SIZE_M


@dataclass(frozen=True, kw_only=True)
class LiftConfig:
    """opening_margin: extra jaw opening on each side of the part, m.
    pad_size: (thickness across the jaw, width along it) of a finger pad, m.
    tip_clearance: fingertip height above the support surface, m.
    max_grasp_depth: deepest the fingertips reach below the part's top, m.
    """

    opening_margin: float = JAW_MARGIN_M
    pad_size: tuple[float, float] = PAD_SIZE_M
    tip_clearance: float = 0.0004
    max_grasp_depth: float = 0.018

    def __post_init__(self) -> None:
        if self.opening_margin < 0 or self.max_grasp_depth <= 0 or min(self.pad_size) <= 0:
            raise ConfigError("LiftConfig needs opening_margin >= 0, max_grasp_depth > 0 and positive pad_size")


SUCTION_DISC_M = 0.02  # radius of the surface patch taken when a suction candidate has no mask, m


def lift_suction(candidate: GraspCandidate, frame: Observation) -> GraspPose:
    """S2's suction pose from the candidate's mask (or a 20 mm disc about its centre): the surface
    point nearest the masked cloud's centroid, approached along its normal."""
    mask = candidate.mask
    if mask is None:
        H, W = frame.shape
        u0, v0 = int(round(candidate.u)), int(round(candidate.v))
        z = frame.depth[min(max(v0, 0), H - 1), min(max(u0, 0), W - 1)]
        r = SUCTION_DISC_M * frame.K[0, 0] / (z if np.isfinite(z) and z > 0 else 1.0)
        vv, uu = np.mgrid[0:H, 0:W]
        mask = (uu - candidate.u) ** 2 + (vv - candidate.v) ** 2 <= r * r
    pose = suction_pose(mask, frame.depth, frame.K, frame.T_world_camera)
    return GraspPose(T_world_grasp=pose.T_world_tool, width_m=0.0, tool="suction")


def centre_depth(depth: np.ndarray, u: float, v: float) -> float:
    """The top surface under (u, v): the nearest valid depth of the 3x3 patch, m."""
    u0, v0 = int(round(u)), int(round(v))
    patch = depth[max(v0 - 1, 0):max(v0 + 2, 0), max(u0 - 1, 0):max(u0 + 2, 0)]
    valid = patch[np.isfinite(patch) & (patch > 0)]
    if valid.size == 0:
        raise NoDepthError(f"no valid depth at the grasp centre ({u:.1f}, {v:.1f})")
    return float(valid.min())


def lift(candidate: GraspCandidate, frame: Observation, config: LiftConfig = LiftConfig(),
         tool: str = "fingers") -> GraspPose:
    """GraspPose for a candidate; raises NoDepthError where the depth gives nothing to grasp.  A candidate's
    approach is taken no further from straight down than the observation's max_tilt_deg (a flat cell's 0:
    straight down)."""
    if tool == "suction":
        return lift_suction(candidate, frame)
    # A 5x5 median, as camera software filters depth: the highest of a few hundred raw noisy readings under
    # a finger would stand ~3 sigma above the surface and lift the fingertips off a thin part.
    frame = dataclasses.replace(frame, depth=cv2.medianBlur(np.ascontiguousarray(frame.depth, np.float32), 5))
    depth_c = candidate.depth_m if candidate.depth_m is not None else centre_depth(frame.depth, candidate.u,
                                                                                     candidate.v)
    c = np.array([candidate.u, candidate.v])
    centre = backproject(c[None], np.array([depth_c]), frame.K, frame.T_world_camera)[0]
    jaw = horizontal_axis(c, candidate.angle, depth_c, frame.K, frame.T_world_camera)
    f = frame.K[0, 0]
    width_m = candidate.width_px * depth_c / f
    max_tilt = getattr(frame, "max_tilt_deg", 0.0)  # a bare Frame (a recorded one) says nothing: top-down
    if candidate.approach is not None and max_tilt > 0 and tilt_deg(candidate.approach) > 0:
        approach = limit_tilt(candidate.approach, max_tilt)  # no further than the cell allows
        return _lift_tilted(centre, jaw, approach, width_m, frame, config)
    # Each pad lands on the highest surface in its column (perspective-correct, from depth).
    inner = width_m / 2 + config.opening_margin
    tops = column_tops(frame, centre, jaw, inner, inner + config.pad_size[0], config.pad_size[1])
    support = max(tops)
    if not np.isfinite(support):
        support = centre[2] - config.max_grasp_depth
    tip_z = max(support + config.tip_clearance, centre[2] - config.max_grasp_depth)
    position = np.array([centre[0], centre[1], tip_z])
    yaw = float(np.arctan2(jaw[1], jaw[0]))
    return GraspPose(T_world_grasp=tool_down_pose(position, yaw), width_m=float(width_m), tool="fingers")



def _lift_tilted(centre: np.ndarray, jaw: np.ndarray, approach: np.ndarray, width_m: float, frame: Observation,
                 config: LiftConfig) -> GraspPose:
    """The fingers come in along `approach` (unit, world): the pads land on the highest surface along it in
    their tilted columns (plus the clearance), no deeper than max_grasp_depth below the centre along it."""
    approach = approach / np.linalg.norm(approach)
    jaw = jaw - (jaw @ approach) * approach
    jaw /= np.linalg.norm(jaw)
    inner = width_m / 2 + config.opening_margin
    tops = column_tops(frame, centre, jaw, inner, inner + config.pad_size[0], config.pad_size[1], approach=approach)
    up = -approach
    centre_h = float(centre @ up)
    support = max(tops)
    if not np.isfinite(support):
        support = centre_h - config.max_grasp_depth
    tip_h = max(support + config.tip_clearance, centre_h - config.max_grasp_depth)
    position = centre + (tip_h - centre_h) * up
    return GraspPose(T_world_grasp=tool_pose(position, approach, jaw), width_m=float(width_m), tool="fingers",
                     pivot=np.array(centre, dtype=float))
