"""Ground-truth oracle: proposes the most graspable visible part from the scene's labels.

The one privileged proposer: it is handed the Truth of each observation (labels and segmentation in
the true camera), chooses its part and pixel with the true camera, and its grasp is then lifted from
the observation like everyone else's, so calibration error reaches it too.

Graspable = well visible (little occlusion: a part on top of a pile is unoccluded), with
both finger footprints free of other parts and of anything standing higher than the
part (tray walls), and the palm's footprint free of anything the palm would meet (a deep bin's walls).
Where the cell allows tilted approaches (Observation.max_tilt_deg), each part is approached as its
pose asks (part_approach), and its footprints are checked along that approach.  Ties are broken by a
small seeded random term, so that over many trials every part type gets picked.  `noise_px` adds Gaussian
pixel noise to the centre for sensitivity studies.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from binpick.detector.candidates import GraspCandidate
from binpick.detector.footprint import column_tops_many, palm_clearance
from binpick.sim.camera import horizontal_axis
from binpick.sim.errors import ConfigError
from binpick.sim.labels import PartLabel
from binpick.sim.observation import Observation, Truth
from binpick.sim.physics import contacts_at
from binpick.sim.poses import DOWN, limit_tilt, tilt_deg
from binpick.sim.robot import JAW_MARGIN_M, PAD_SIZE_M

FREE_JAW_ANGLES = np.linspace(0.0, np.pi, 12, endpoint=False)
MIN_VISIBILITY = 0.3
FINGER_M = (0.010, PAD_SIZE_M[1])  # one finger's extent (along the jaw, across it), m
FINGER_SLACK_M = 0.003  # clearance kept around each finger, m
TALLER_M = 0.004  # a finger column holding anything this much above the grasp centre is blocked
TIE_BREAK = 0.05


TILT_MIN_DEG = 3.0  # a part lying this close to flat is taken straight down


def part_approach(scene, instance: int, max_tilt_deg: float) -> np.ndarray | None:
    """The approach a part's pose asks for (unit, world; None: straight down), at most max_tilt_deg from
    straight down: across a part on its side, the direction nearest straight down square to its axis; onto a
    disc or a part lying flat, against the normal of its face."""
    part = scene.parts[instance]
    pt = part.type
    R_world_part = scene.part_pose(part)[:3, :3]
    if pt.rest == "side":  # an axial part: any approach square to the axis closes across it
        axis = R_world_part @ pt.long_axis
        approach = DOWN - (DOWN @ axis) * axis
    else:  # the face it rests on, as it lies now
        up_in_rest = Rotation.from_quat(pt.rest_quat, scalar_first=True).inv().apply([0.0, 0.0, 1.0])
        approach = -(R_world_part @ up_in_rest)
        approach = approach if approach @ DOWN > 0 else -approach  # a disc upside down: the other face
    if not np.linalg.norm(approach) > 1e-6 or tilt_deg(approach) < TILT_MIN_DEG:
        return None
    return limit_tilt(approach, max_tilt_deg)


RETRY_PENALTY = 1.0  # the part an attempt just failed on, still in place, ranks below every other
RETRY_SAME_M = 0.005  # the part proposed last counts as untouched within this of where it was
STACKED_PENALTY = 0.5  # in a poured heap, a part lying on another ranks below the free ones


def stacked_parts(scene) -> set[int]:
    """The parts that rest on another where the closing fingers reach: a contact with another part below the
    part's grasp point, within its grasp width (and the jaw's margin) of it horizontally (the fingers would take
    both, as they do two stacked washers).  Contacts of a scratch state (sim.physics.contacts_at): the scene's
    sleeping parts have none of their own."""
    m = scene.model
    scratch = contacts_at(m, scene.data.qpos)
    owner = np.full(m.ngeom, -1)
    for p in scene.parts:
        owner[list(p.geom_ids)] = p.index
    centres = {p.index: scene.part_point(p) for p in scene.parts if not p.deformable}
    out = set()
    for c in scratch.contact[: scratch.ncon]:
        a, b = owner[c.geom[0]], owner[c.geom[1]]
        if a < 0 or b < 0 or a == b:
            continue
        for upper in (int(a), int(b)):
            centre, pt = centres[upper], scene.parts[upper].type
            if c.pos[2] < centre[2] and np.hypot(*(c.pos[:2] - centre[:2])) < pt.grasp_width / 2 + JAW_MARGIN_M:
                out.add(upper)
    return out


class OracleProposer:
    name = "oracle"
    privileged = True

    def __init__(self, *, noise_px: float = 0.0, seed: int = 0) -> None:
        if not 0 <= noise_px <= 100:  # NaN fails too
            raise ConfigError(f"noise_px must be 0-100 px, got {noise_px}")
        self.noise_px = noise_px
        self.rng = np.random.default_rng(seed)
        self.last_pick: tuple[int, np.ndarray] | None = None  # (instance, grasp point) proposed last, this scene

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.last_pick = None

    def _blocked(self, label: PartLabel, angles, frame: Observation, seg: np.ndarray,
                 approach: np.ndarray | None = None) -> tuple[float, float]:
        """(how badly the gripper is blocked, in [0, 1], jaw angle) at the least blocked of `angles`, coming in
        along `approach` (None: straight down): the minimum over the angles of _fingers_blocked, or 1 where
        the palm would meet something (_palm_blocked; checked only for the angles that could win)."""
        blocked_at = self._fingers_blocked(label, angles, frame, seg, approach)
        for blocked, angle in sorted(zip(blocked_at, angles, strict=True)):
            if blocked >= 1.0:
                break
            if not self._palm_blocked(label, angle, frame, approach):
                return blocked, angle
        return 1.0, float(min(angles))

    @staticmethod
    def _jaw(label: PartLabel, angle: float, frame: Observation, approach) -> tuple[np.ndarray, float]:
        """(the jaw axis, world; the grasp centre's height along -approach, m) at this jaw angle."""
        jaw = horizontal_axis(label.center_uv, angle, label.center_depth, frame.K, frame.T_world_camera)
        if approach is None:
            return jaw, float(label.grasp_point_world[2])
        jaw = jaw - (jaw @ approach) * approach
        return jaw / np.linalg.norm(jaw), float(label.grasp_point_world @ -approach)

    def _palm_blocked(self, label: PartLabel, angle: float, frame: Observation, approach) -> bool:
        """Whether the palm would meet a wall (or a taller neighbour) before the fingertips reach the part."""
        jaw, centre_h = self._jaw(label, angle, frame, approach)
        return palm_clearance(frame, label.grasp_point_world, jaw, centre_h, approach) < 0.0

    def _fingers_blocked(self, label: PartLabel, angles, frame: Observation, seg: np.ndarray,
                         approach: np.ndarray | None = None) -> list[float]:
        """How badly the fingers are blocked at each jaw angle, in [0, 1].

        1 if either finger column holds something standing higher than the part
        (a tray wall), else the fraction of the footprints covered by other parts."""
        jaws, centre_h = zip(*(self._jaw(label, a, frame, approach) for a in angles), strict=True)
        inner = label.width_m / 2 + JAW_MARGIN_M - FINGER_SLACK_M
        tops = column_tops_many(frame, label.grasp_point_world, np.array(jaws), inner,
                                inner + FINGER_M[0] + 2 * FINGER_SLACK_M, FINGER_M[1] + 2 * FINGER_SLACK_M,
                                approach=approach)
        return [1.0 if max(t) > h + TALLER_M else self._footprints_covered(label, a, inner, frame, seg)
                for t, h, a in zip(tops, centre_h, angles, strict=True)]

    @staticmethod
    def _footprints_covered(label: PartLabel, angle: float, inner: float, frame: Observation,
                            seg: np.ndarray) -> float:
        """The fraction of the two finger footprints (sampled in the image; their inner edges `inner` m from the
        grasp centre) covered by other parts."""
        H, W = frame.shape
        px_per_m = frame.K[0, 0] / label.center_depth
        reach = (inner + FINGER_M[0] / 2) * px_per_m
        jaw_px = np.array([np.cos(angle), np.sin(angle)])
        across = np.array([-jaw_px[1], jaw_px[0]])
        a = np.linspace(-0.5, 0.5, 5) * FINGER_M[0] * px_per_m
        b = np.linspace(-0.5, 0.5, 9) * FINGER_M[1] * px_per_m
        hits = total = 0
        for side in (-1.0, 1.0):
            pts = label.center_uv + side * reach * jaw_px + a[:, None, None] * jaw_px + b[None, :, None] * across
            pts = np.round(pts.reshape(-1, 2)).astype(int)
            inside = (pts[:, 0] >= 0) & (pts[:, 0] < W) & (pts[:, 1] >= 0) & (pts[:, 1] < H)
            under = seg[pts[inside, 1], pts[inside, 0]]
            hits += int(np.sum((under >= 0) & (under != label.instance))) + int(np.sum(~inside))
            total += len(pts)
        return hits / total

    def propose(self, observation: Observation, truth: Truth) -> list[GraspCandidate]:
        # The part and its pixel are chosen in the true camera; lifting then uses the observation's own.
        view = dataclasses.replace(observation, K=truth.K, T_world_camera=truth.T_world_camera)
        scene = truth.scene
        suction = scene is not None and scene.tool == "suction"
        stacked = stacked_parts(scene) if scene is not None and scene.cell.pours else set()
        candidates = []
        for label in truth.labels:
            if label.box is None or label.visibility < MIN_VISIBILITY:
                continue
            approach = None
            if suction:  # a needle needs no room beside the part, only a way in
                angle, blocked = label.angle, 0.0 if scene.cell.reachable(label.grasp_point_world) else 1.0
            else:
                if observation.max_tilt_deg > 0:
                    approach = part_approach(scene, label.instance, observation.max_tilt_deg)
                angles = FREE_JAW_ANGLES if label.free_jaw else [label.angle]
                blocked, angle = self._blocked(label, angles, view, truth.seg, approach)
            if label.instance in stacked:
                blocked = max(blocked, STACKED_PENALTY)
            if self._failed_here(label):
                blocked = max(blocked, RETRY_PENALTY)
            score = label.visibility - 2.0 * blocked + self.rng.uniform(0.0, TIE_BREAK)
            uv = label.center_uv + (self.rng.normal(0.0, self.noise_px, 2) if self.noise_px else 0.0)
            candidates.append(GraspCandidate(
                u=float(uv[0]), v=float(uv[1]), angle=float(angle), width_px=label.width_px, score=float(score),
                class_id=label.class_id, box=label.box, instance=label.instance,
                mask=(truth.seg == label.instance) if suction else None,
                approach=None if approach is None else tuple(float(x) for x in approach),
            ))
        ranked = sorted(candidates, key=lambda c: -c.score)
        if ranked:
            best = next(lab for lab in truth.labels if lab.instance == ranked[0].instance)
            self.last_pick = (best.instance, np.array(best.grasp_point_world))
        return ranked

    def _failed_here(self, label: PartLabel) -> bool:
        """Whether the part proposed last in this scene is still where it was: the attempt on it failed (in a
        clutter-removal round, the next attempt then goes to another part first)."""
        return self.last_pick is not None and label.instance == self.last_pick[0] and \
            float(np.linalg.norm(np.asarray(label.grasp_point_world) - self.last_pick[1])) < RETRY_SAME_M
