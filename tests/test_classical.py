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
    """filled_window fills a hole without depth, keeps a washer's hole (it shows the floor), returns the mask's box
    one pixel wider (clipped at the image's edge) and reads only the window it is told holds the mask."""
    from binpick.detector.classical.support import filled_window

    yy, xx = np.mgrid[0:40, 0:40]
    r = np.hypot(xx - 20, yy - 20)
    ring = (r >= 5) & (r <= 12)  # a washer: its hole shows the floor, with depth
    depth = np.full((40, 40), 0.68, np.float32)
    filled, window = filled_window(ring, depth)
    assert window == (slice(7, 34), slice(7, 34))
    np.testing.assert_array_equal(filled, ring[window])
    bar = (np.abs(xx - 20) <= 10) & (np.abs(yy - 20) <= 3)
    holey = bar.copy()
    holey[19:21, 14:16] = False  # the sensor lost these pixels: no depth there
    depth[19:21, 14:16] = 0.0
    filled, window = filled_window(holey, depth)
    np.testing.assert_array_equal(filled, bar[window])
    stray = holey.copy()
    stray[0, 0] = True  # outside the window the caller names: not read
    assert filled_window(stray, depth, within=(slice(16, 24), slice(10, 31)))[1] == window
    edge = np.zeros((40, 40), bool)
    edge[0:5, 30:40] = True
    assert filled_window(edge, depth)[1] == (slice(0, 6), slice(29, 40))


def test_the_compiled_order_statistics_are_numpys_bit_for_bit():
    """quantile and median give np.percentile's and np.median's values exactly: odd and even sizes, ties, sorted
    and constant arrays (quickselect's hard cases), both precisions for the median (quantile's are float64's:
    numpy interpolates float32 in float32), and NaN where a value is NaN."""
    from binpick.detector.footprint import TOP_QUANTILE
    from binpick.detector.order_statistics import median, quantile

    rng = np.random.default_rng(0)
    for n in [*range(1, 120), 401, 4000]:
        for dtype in (np.float64, np.float32):
            values = rng.normal(0.01, 0.003, n).astype(dtype)
            if n % 3 == 0:
                values = np.round(values, 4)  # ties
            elif n % 5 == 0:
                values = np.sort(values) if n % 2 else np.full(n, dtype(0.01))  # sorted, all equal
            for q in (TOP_QUANTILE, 70.0, 0.0, 100.0) if dtype == np.float64 else ():
                assert quantile(values, q) == np.percentile(values, q), (n, dtype, q)
            assert median(values) == np.median(values), (n, dtype)
    with_nan = np.array([0.1, np.nan, 0.3])
    assert np.isnan(median(with_nan)) and np.isnan(quantile(with_nan, TOP_QUANTILE))


def _column_top(frame, centre, jaw, sign, inner, outer, across):
    """One straight-down finger column by its definition (detector/footprint.py): the pixels of its prism's
    image window, lifted, kept inside its footprint, their TOP_QUANTILE height (-inf if none)."""
    from binpick.detector.footprint import COLUMN_HEIGHT, TOP_QUANTILE
    from binpick.sim.camera import backproject

    up, side_axis = np.array([0.0, 0.0, 1.0]), np.cross([0.0, 0.0, 1.0], jaw)
    feet = [centre + sign * a * jaw + b * side_axis for a in (inner, outer) for b in (-across / 2, across / 2)]
    uv, _ = project(np.array(feet + [f + COLUMN_HEIGHT * up for f in feet]), frame.K, frame.T_world_camera)
    (u0, v0), (u1, v1) = np.floor(uv.min(0)).astype(int).clip(0), np.ceil(uv.max(0)).astype(int)
    vv, uu = np.mgrid[v0:min(v1, frame.shape[0] - 1) + 1, u0:min(u1, frame.shape[1] - 1) + 1]
    z = frame.depth[vv, uu].ravel()
    ok = np.isfinite(z) & (z > 0)
    pts = backproject(np.column_stack([uu.ravel(), vv.ravel()])[ok], z[ok], frame.K, frame.T_world_camera)
    rel = pts[:, :2] - centre[:2]
    along, side = sign * rel @ jaw[:2], rel @ side_axis[:2]
    inside = (along >= inner) & (along <= outer) & (np.abs(side) <= across / 2)
    return np.percentile(pts[inside, 2], TOP_QUANTILE) if inside.any() else -np.inf


@pytest.fixture(scope="module")
def dense_scene():
    """bin-dense-v0 as configured (realistic sensing: noisy depth), seed 0, settled."""
    from binpick.controllers.start_pose import make_scene
    from binpick.sim.config import scene_config

    scene = make_scene(scene_config("bin-dense-v0"))
    scene.reset(0)
    yield scene
    scene.close()


def test_finger_columns_of_many_jaws_keep_each_column_as_defined(dense_scene):
    """The windows' union is lifted once; each column must still give what its own window gives."""
    from binpick.detector.classical_proposer import FINGER_M, FREE_ANGLES
    from binpick.detector.footprint import column_tops_many
    from binpick.sim.camera import horizontal_axis

    frame = dense_scene.observe(TOP_CAMERA)
    labels = [lab for lab in ground_truth(dense_scene, frame, TOP_CAMERA) if lab.box is not None]
    spread = 0
    for lab in labels:
        (u, v), centre = lab.center_uv, lab.grasp_point_world
        depth = float(np.linalg.norm(centre - frame.T_world_camera[:3, 3]))
        jaws = np.array([horizontal_axis((u, v), a, depth, frame.K, frame.T_world_camera) for a in FREE_ANGLES])
        inner, outer = 0.004, 0.004 + FINGER_M[0]
        many = column_tops_many(frame, centre, jaws, inner, outer, FINGER_M[1])
        defined = np.array([[_column_top(frame, centre, jaw, sign, inner, outer, FINGER_M[1]) for sign in (1.0, -1.0)]
                            for jaw in jaws])
        np.testing.assert_array_equal(many, defined)
        spread += int(np.ptp(defined[np.isfinite(defined)]) > 1e-3)
    assert spread > 0  # some part has a neighbour in some of its columns: the comparison means something


def test_support_plane_is_the_tray_floor(settled_scene):
    from binpick.detector.classical.support import fit_support_plane

    frame = settled_scene.observe(TOP_CAMERA)
    n, d = fit_support_plane(frame)
    assert n[2] > 0.9999  # the floor is level, and n points up towards the camera
    assert -d / n[2] == pytest.approx(settled_scene.cell.floor_z, abs=2e-4)  # ideal depth: the floor's own height


def test_a_terminal_is_gripped_by_its_sleeve_where_asked():
    """The fixture's ring and fork terminals are gripped by their crimp sleeve (the label's grasp point), which the
    blob's own centre and axis miss: the mask stage with sleeves=True finds it from depth, with the jaw across it."""
    from binpick.controllers.start_pose import make_scene
    from binpick.detector.box_grasps import box_grasps
    from binpick.sim.config import scene_config
    from binpick.sim.observation import capture

    scene = make_scene(scene_config("fixture-v0"))
    try:
        scene.reset(0)
        observation, truth, _ = capture(scene)
    finally:
        scene.close()
    labels = [lab for lab in truth.labels if lab.box is not None and "terminal" in lab.type_name]
    assert len(labels) >= 2
    boxes = np.array([lab.box for lab in labels], dtype=float)

    def errors(sleeves):
        """(centre px, jaw deg) of each terminal's grasp against its label's"""
        out = []
        for c in box_grasps(observation, boxes, np.ones(len(labels)), [lab.class_id for lab in labels],
                            sleeves=sleeves):
            lab = labels[int(np.argmin(np.abs(boxes - np.array(c.box)).sum(axis=1)))]
            out.append((np.hypot(c.u - lab.center_uv[0], c.v - lab.center_uv[1]),
                        np.degrees(angle_difference(c.angle, lab.angle))))
        return np.array(out)

    sleeve, blob = errors(True), errors(False)
    assert len(sleeve) == len(blob) == len(labels)
    assert sleeve[:, 0].max() < 2.0 and np.median(blob[:, 0]) > 8.0  # the blob's centre lies on the ring or fork
    assert np.median(sleeve[:, 1]) < 5.0 < np.median(blob[:, 1])  # its axis is the whole part's, not the sleeve's
