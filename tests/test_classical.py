import cv2
import numpy as np
import pytest

from binpick.detector.classical.angle import canny_angle, foreground_mask, pca_angle
from binpick.detector.classical.aspect import aspect_ratio_angle
from binpick.detector.classical.box_segment import box_mask, mask_iou
from binpick.detector.classical.depth_repair import repair_depth
from binpick.detector.classical.suction import pick_order, rotation_between, suction_pose
from binpick.detector.evaluation import angle_difference
from binpick.sim.camera import intrinsics_from_fovy, project
from binpick.sim.labels import ground_truth
from binpick.sim.scene import TOP_CAMERA


def _bar(angle_deg: float, size=(120, 160)):
    img = np.full(size, 200, np.uint8)
    c = (80, 60)
    box = cv2.boxPoints((c, (70, 10), angle_deg)).astype(np.int32)
    cv2.fillPoly(img, [box], 40)
    return img


@pytest.mark.parametrize("deg", [0, 30, 45, 90, 135, 170])
def test_pca_and_canny_find_a_bar_angle(deg):
    gray = _bar(deg)
    box = (20, 10, 140, 110)
    truth = np.deg2rad(deg)
    assert np.degrees(angle_difference(pca_angle(foreground_mask(gray, box)), truth)) < 1.5
    assert np.degrees(angle_difference(canny_angle(gray, box), truth)) < 3.0


def test_aspect_ratio_table_of_s1():
    assert np.degrees(aspect_ratio_angle((0, 0, 100, 50))) == pytest.approx(0.0)
    assert np.degrees(aspect_ratio_angle((0, 0, 100, 60))) == pytest.approx(10.0)
    assert np.degrees(aspect_ratio_angle((0, 0, 100, 160))) == pytest.approx(80.0)
    assert np.degrees(aspect_ratio_angle((0, 0, 10, 100))) == pytest.approx(90.0)
    with pytest.raises(ValueError):
        aspect_ratio_angle((0, 0, 0, 10))


def test_depth_repair_fills_holes_on_a_slope():
    yy, xx = np.mgrid[0:60, 0:80]
    truth = (0.6 + 0.001 * xx + 0.0005 * yy).astype(np.float32)
    holey = truth.copy()
    holey[20:30, 30:45] = 0.0
    holey[5, 5] = np.nan
    fixed = repair_depth(holey, (0, 0, 80, 60))
    assert np.isfinite(fixed).all() and (fixed > 0).all()
    assert np.abs(fixed - truth)[20:30, 30:45].mean() < 0.0025  # the slope spans 15 mm across the hole
    assert np.abs(fixed - truth)[20:30, 30:45].mean() < np.abs(truth[20:30, 30:45] - np.median(truth)).mean()
    outside = repair_depth(holey, (0, 0, 10, 10))
    assert outside[25, 35] == 0.0  # holes outside the box stay


def test_box_prompted_segmentation_matches_ground_truth(settled_scene):
    frame = settled_scene.observe(TOP_CAMERA)
    ious = []
    for lab in ground_truth(settled_scene, frame, TOP_CAMERA):
        if lab.box is None:
            continue
        x0, y0, x1, y1 = lab.box
        ious.append(mask_iou(box_mask(frame.rgb, frame.depth, (x0 - 2, y0 - 2, x1 + 2, y1 + 2)),
                             frame.seg == lab.instance))
    assert np.mean(ious) > 0.85


def test_suction_pose_on_a_tilted_plane():
    K = intrinsics_from_fovy(45, 160, 120)
    T_world_camera = np.eye(4)
    T_world_camera[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down from z = 1
    T_world_camera[2, 3] = 1.0
    normal = np.array([0.3, 0.0, 1.0]) / np.linalg.norm([0.3, 0.0, 1.0])
    # Plane through the origin with that normal, rendered as planar depth.
    vv, uu = np.mgrid[0:120, 0:160]
    rays = np.stack([(uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], np.ones_like(uu, float)], -1)
    rays_w = rays @ T_world_camera[:3, :3].T
    t = -(T_world_camera[:3, 3] @ normal) / (rays_w @ normal)
    depth = t.astype(np.float32)  # planar depth equals t since the ray's camera z is 1
    mask = np.zeros((120, 160), bool)
    mask[40:80, 50:110] = True
    pose = suction_pose(mask, depth, K, T_world_camera)
    assert np.degrees(np.arccos(abs(pose.normal @ normal))) < 1.0
    assert pose.normal[2] > 0  # faces the camera
    np.testing.assert_allclose(pose.T_world_tool[:3, 2], -pose.normal, atol=1e-9)
    uv, _ = project(pose.point[None], K, T_world_camera)
    assert mask[int(round(uv[0, 1])), int(round(uv[0, 0]))]


def test_rodrigues_rotation_and_pick_order():
    for b in ([0, 0, 1], [0, 0, -1], [1, 2, 3]):
        b = np.array(b, float) / np.linalg.norm(b)
        R = rotation_between(np.array([0.0, 0.0, 1.0]), b)
        np.testing.assert_allclose(R @ [0, 0, 1], b, atol=1e-9)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert pick_order([0.9, 0.5, 0.95, 0.85], [100, 900, 50, 400]) == [3, 0, 2]


def test_classical_proposer_finds_every_part(settled_scene):
    from binpick.detector.classical_proposer import ClassicalProposer

    frame = settled_scene.observe(TOP_CAMERA)
    labels = [lab for lab in ground_truth(settled_scene, frame, TOP_CAMERA) if lab.box is not None]
    cands = ClassicalProposer().propose(frame)
    assert len(cands) == len(labels)
    for lab in labels:
        nearest = min(cands, key=lambda c: np.hypot(c.u - lab.center_uv[0], c.v - lab.center_uv[1]))
        assert np.hypot(nearest.u - lab.center_uv[0], nearest.v - lab.center_uv[1]) < 3.0
        assert nearest.class_id == lab.class_id


def test_dropout_holes_are_filled_and_real_holes_kept():
    from binpick.detector.classical.support import fill_dropout_holes

    yy, xx = np.mgrid[0:40, 0:40]
    r = np.hypot(xx - 20, yy - 20)
    ring = (r >= 5) & (r <= 12)  # a washer: its hole shows the floor, with depth
    depth = np.full((40, 40), 0.68, np.float32)
    np.testing.assert_array_equal(fill_dropout_holes(ring, depth), ring)
    bar = (np.abs(xx - 20) <= 10) & (np.abs(yy - 20) <= 3)
    holey = bar.copy()
    holey[19:21, 14:16] = False  # the sensor lost these pixels: no depth there
    depth[19:21, 14:16] = 0.0
    np.testing.assert_array_equal(fill_dropout_holes(holey, depth), bar)
