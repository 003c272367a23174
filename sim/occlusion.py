"""Partial occlusion as a controlled condition (SceneConfig.occlusion; S0's robustness study, "30% synthetic
occlusion"): after settling, each rigid part the scene's camera sees is given a paper strip lying flat just
above it, sized so that it hides the requested share of the part's visible pixels.

The strip is drawn only (no contacts, no mass) and rides with its part, so the physics of every pick is the
same as without it.  The colour image and the segmentation show it; the depth camera does not (its geom group is
left out of the depth pass, spec_build.OCCLUDER_GROUP): S0's occlusion is synthetic, of the image, and a strip in
the depth would stop every proposer's depth-based lift, the oracle's included, on the paper.  So a change in
success is the detector's alone.  How it is sized: the part's visible pixels
are cast onto the horizontal plane of the strip (1 mm above the part's highest visible point); along a drawn
direction in that plane the strip covers the pixels beyond the (1 - share) quantile, across it the part's
whole extent.  So it hides the share of that part exactly, up to ties; strips of neighbours in a pile may hide
a little more, which `place_occluders` measures and returns.
"""

from __future__ import annotations

import mujoco
import numpy as np

from binpick.sim.camera import backproject
from binpick.sim.spec_build import occluder_name

MIN_VISIBLE_PX = 12  # a part seen by fewer pixels is left uncovered
STRIP_LIFT_M = 0.001  # the strip's height above the part's highest visible point
STRIP_HALF_THICKNESS_M = 0.0002
MARGIN_M = 0.0005  # the strip reaches this far past the part's pixels (on the far end and across)


def place_occluders(scene, share: float, rng: np.random.Generator) -> dict:
    """Size and place each seen rigid part's strip to hide `share` (0-1) of its visible pixels in the scene's
    camera, directions drawn from rng.  Returns what was drawn and measured: {"share": asked, "parts": parts
    covered, "hidden_mean" / "hidden_min" / "hidden_max": the share of each covered part's formerly visible
    pixels hidden afterwards (by its strip and any neighbour's)}."""
    m, d = scene.model, scene.data
    renderer, camera = scene.renderer, scene.camera
    K, T_world_camera = renderer.intrinsics(camera), renderer.camera_pose(camera)
    seg, depth = renderer.segmentation(camera), renderer.depth(camera)
    camera_pos = T_world_camera[:3, 3]
    covered: dict[int, np.ndarray] = {}
    for part in scene.parts:
        if part.deformable:
            continue
        yaw = float(rng.uniform(-np.pi, np.pi))  # drawn for every rigid part: the draws do not hang on visibility
        mask = seg == part.index
        if mask.sum() < MIN_VISIBLE_PX:
            continue
        v, u = np.nonzero(mask)
        points = backproject(np.stack([u, v], axis=1) + 0.5, depth[v, u], K, T_world_camera)  # pixel centres
        z_strip = float(points[:, 2].max()) + STRIP_LIFT_M
        # where each pixel's ray crosses the strip's plane
        lam = (z_strip - camera_pos[2]) / (points[:, 2] - camera_pos[2])
        on_plane = camera_pos[:2] + lam[:, None] * (points[:, :2] - camera_pos[:2])
        along, across = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
        s, t = on_plane @ along, on_plane @ across
        s0, s1 = float(np.quantile(s, 1.0 - share)), float(s.max()) + MARGIN_M
        t0, t1 = float(t.min()) - MARGIN_M, float(t.max()) + MARGIN_M
        centre_world = np.array([*(0.5 * (s0 + s1) * along + 0.5 * (t0 + t1) * across), z_strip])
        _set_strip(m, d, part, centre_world, yaw, (0.5 * (s1 - s0), 0.5 * (t1 - t0)))
        covered[part.index] = mask
    mujoco.mj_forward(m, d)
    if not covered:
        return {"share": share, "parts": 0}
    seg_after = renderer.segmentation(camera)
    hidden = [1.0 - float((seg_after[mask] == index).mean()) for index, mask in covered.items()]
    return {"share": share, "parts": len(hidden), "hidden_mean": round(float(np.mean(hidden)), 4),
            "hidden_min": round(min(hidden), 4), "hidden_max": round(max(hidden), 4)}


def _set_strip(m: mujoco.MjModel, d: mujoco.MjData, part, centre_world: np.ndarray, yaw: float,
               half_sides: tuple[float, float]) -> None:
    """Put the part's strip (a box geom of its body) at centre_world (m), flat, long side along yaw (rad)."""
    geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, occluder_name(part.index))
    R_world_body = d.xmat[part.body_id].reshape(3, 3)
    c, s = np.cos(yaw), np.sin(yaw)
    R_world_strip = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, (R_world_body.T @ R_world_strip).ravel())
    m.geom_sameframe[geom] = 0  # compiled at the body's origin, it would otherwise be kept there
    m.geom_pos[geom] = R_world_body.T @ (centre_world - d.xpos[part.body_id])
    m.geom_quat[geom] = quat
    m.geom_size[geom] = [*half_sides, STRIP_HALF_THICKNESS_M]
    m.geom_rbound[geom] = float(np.linalg.norm(m.geom_size[geom]))
