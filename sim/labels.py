"""Ground-truth labels of the parts seen in a Frame.

Definitions (DESIGN.md): the visible box is the tight box of the part's visible
pixels; visibility = visible pixels / pixels of the part rendered alone; the area
ratio rho = box_w * box_h / (H * W) (S0 eq. 1, small when rho < 0.01).  The grasp
centre is the projection of the part type's grasp frame; the jaw angle is measured
in the image from +u towards +v, in [0, pi).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from binpick.sim.camera import Frame, project

SMALL_AREA_RATIO = 0.01


@dataclass(frozen=True)
class PartLabel:
    """Ground truth of one part in one frame.

    box: (x0, y0, x1, y1) visible box in px (x1, y1 exclusive), or None if unseen.
    center_uv: (2,) grasp centre in px.  angle: jaw angle in the image, rad.
    width_px: jaw opening that touches the part, px.  center_depth: camera depth of the
    grasp centre, m.  grasp_point_world, jaw_axis_world: (3,) in the world frame.
    free_jaw: any jaw angle grips the part (a flat washer).
    """

    instance: int
    type_name: str
    class_id: int
    class_name: str
    box: tuple[int, int, int, int] | None
    visible_px: int
    full_px: int
    visibility: float
    area_ratio: float
    center_uv: np.ndarray
    angle: float
    width_px: float
    width_m: float
    center_depth: float
    grasp_point_world: np.ndarray
    jaw_axis_world: np.ndarray
    free_jaw: bool

    @property
    def is_small(self) -> bool:
        return self.area_ratio < SMALL_AREA_RATIO

    @property
    def occlusion(self) -> float:
        """Fraction of the part hidden by others, 1 - visibility."""
        return 1.0 - self.visibility

    def to_dict(self) -> dict:
        """JSON-ready record; `from_dict` reads it back exactly."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value = [float(x) for x in value]
            elif isinstance(value, tuple):
                value = [int(x) for x in value]
            elif isinstance(value, np.generic):
                value = value.item()
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, d: dict) -> PartLabel:
        kw = dict(d)
        kw["box"] = tuple(kw["box"]) if kw["box"] is not None else None
        for name in ("center_uv", "grasp_point_world", "jaw_axis_world"):
            kw[name] = np.asarray(kw[name], dtype=float)
        return cls(**kw)


def grasp_frame_world(T_world_part: np.ndarray, part_type) -> tuple[np.ndarray, np.ndarray, bool]:
    """Grasp centre (3,), horizontal jaw axis (3,) and whether the jaw angle is free.

    The jaw runs horizontally across (or, for jaw "along", with) the part's long axis; a "free"
    part standing upright (axis within 25 degrees of vertical) may be gripped at any angle, as
    may any part whose long axis stands vertical."""
    R, t = T_world_part[:3, :3], T_world_part[:3, 3]
    centre = R @ np.asarray(part_type.grasp_point) + t
    axis = R @ part_type.long_axis
    if part_type.jaw == "free" and abs(R[2, 2]) > 0.9:
        return centre, np.array([1.0, 0.0, 0.0]), True
    if part_type.jaw == "along":
        jaw = np.array([axis[0], axis[1], 0.0])
    else:
        jaw = np.cross([0.0, 0.0, 1.0], axis)
    n = np.linalg.norm(jaw)
    if n < 1e-6:  # the long axis stands vertical: any horizontal jaw
        return centre, np.array([1.0, 0.0, 0.0]), True
    return centre, jaw / n, False


def _grasp_in_image(scene, part, K: np.ndarray, T_world_camera: np.ndarray):
    """The part's grasp frame (centre, jaw axis, free) and its image: uv (2, 2) px of the centre and of a point
    1 cm along the jaw, their depths z (2,) m, the jaw angle in the image, rad."""
    centre, jaw, free = grasp_frame_world(scene.part_pose(part), part.type)
    uv, z = project(np.vstack([centre, centre + 0.01 * jaw]), K, T_world_camera)
    d = uv[1] - uv[0]
    return centre, jaw, free, uv, z, float(np.arctan2(d[1], d[0]) % np.pi)


def grasp_centre_uv(scene, part, K: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
    """(2,) px: the part's grasp centre in the image, as its PartLabel's center_uv (without the renders a
    whole label needs)."""
    return _grasp_in_image(scene, part, K, T_world_camera)[3][0]


def ground_truth(scene, frame: Frame, camera: str) -> list[PartLabel]:
    """Labels of every part in the scene for this frame (unseen parts have box None)."""
    H, W = frame.shape
    full = scene.renderer.isolated_masks(camera, [p.index for p in scene.parts])
    f = frame.K[0, 0]
    visible_px = np.bincount(frame.seg.ravel() + 1, minlength=len(scene.parts) + 1)[1:]  # one pass over the image
    extents = ndimage.find_objects(frame.seg + 1)  # each part's (rows, columns) slices, None where unseen
    labels = []
    for part in scene.parts:
        pt = part.type
        visible = int(visible_px[part.index])
        full_px = int(full[part.index].sum())
        box = None
        if visible:
            rows, cols = extents[part.index]
            box = (cols.start, rows.start, cols.stop, rows.stop)
        area = (box[2] - box[0]) * (box[3] - box[1]) if box else 0
        centre, jaw, free, uv, z, angle = _grasp_in_image(scene, part, frame.K, frame.T_world_camera)
        labels.append(PartLabel(
            instance=part.index, type_name=pt.name, class_id=pt.class_id, class_name=pt.class_name, box=box,
            visible_px=visible, full_px=full_px, visibility=visible / full_px if full_px else 0.0,
            area_ratio=area / float(H * W), center_uv=uv[0], angle=angle,
            width_px=float(pt.grasp_width * f / z[0]), width_m=pt.grasp_width, center_depth=float(z[0]),
            grasp_point_world=centre, jaw_axis_world=jaw, free_jaw=free,
        ))
    return labels
