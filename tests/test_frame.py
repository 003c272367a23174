import numpy as np

from binpick.controllers.start_pose import make_scene
from binpick.sim.camera import backproject, project
from binpick.sim.labels import ground_truth
from binpick.sim.scene import TOP_CAMERA


def test_frame_shapes_and_dtypes(settled_scene):
    f = settled_scene.observe(TOP_CAMERA)
    H, W = settled_scene.config.height, settled_scene.config.width
    assert f.rgb.shape == (H, W, 3) and f.rgb.dtype == np.uint8
    assert f.depth.shape == (H, W) and f.depth.dtype == np.float32
    assert f.seg.shape == (H, W) and f.seg.dtype == np.int32
    assert f.K.shape == (3, 3) and f.T_world_camera.shape == (4, 4)
    assert set(np.unique(f.seg)) <= set(range(-1, len(settled_scene.parts)))
    assert f.rgb.std() > 5  # a real image, not a blank


def test_depth_of_the_tray_floor_is_right_to_1mm(settled_scene):
    f = settled_scene.observe(TOP_CAMERA)
    floor = np.array([*settled_scene.cell.pick_centre, settled_scene.cell.floor_z])
    uv, z = project(floor[None], f.K, f.T_world_camera)
    assert abs(z[0] - settled_scene.config.camera_height) < 1e-9
    # Every empty floor pixel near the centre lies on the tray floor's plane.
    v0, u0 = np.round(uv[0][::-1]).astype(int)
    win = (slice(v0 - 40, v0 + 40), slice(u0 - 40, u0 + 40))
    empty = f.seg[win] < 0
    vv, uu = np.mgrid[win]
    pts = backproject(np.column_stack([uu[empty], vv[empty]]), f.depth[win][empty], f.K, f.T_world_camera)
    assert empty.sum() > 1000
    assert np.abs(pts[:, 2] - settled_scene.cell.floor_z).max() < 0.001


def test_projected_part_points_land_on_that_part(settled_scene):
    """The centre of every collision geom of an unoccluded part projects onto that part's pixels."""
    f = settled_scene.observe(TOP_CAMERA)
    checked = 0
    for label in ground_truth(settled_scene, f, TOP_CAMERA):
        if label.visibility < 0.95:
            continue
        part = settled_scene.parts[label.instance]
        collision = [g for g in part.geom_ids if settled_scene.model.geom_group[g] == 3]
        centres = settled_scene.data.geom_xpos[collision]
        uv, _ = project(centres, f.K, f.T_world_camera)
        for u, v in np.round(uv).astype(int):
            assert f.seg[v, u] == label.instance
            assert label.box[0] <= u < label.box[2] and label.box[1] <= v < label.box[3]
            checked += 1
        assert 0 < label.area_ratio < 0.01  # small parts, S0 eq. 1
    assert checked >= 10


def test_light_changes_the_image_not_the_labels():
    from binpick.sim.config import SceneConfig

    means = []
    for light in (1.0, 0.4):
        scene = make_scene(SceneConfig(parts=3, light=light, width=160, height=120))
        scene.reset(1)
        f = scene.observe(TOP_CAMERA)
        means.append((f.rgb.mean(), f.seg.copy()))
        scene.close()
    assert means[1][0] < means[0][0] - 5
    np.testing.assert_array_equal(means[0][1], means[1][1])


def test_grouped_isolation_renders_equal_one_part_at_a_time(settled_scene):
    r = settled_scene.renderer
    n = len(settled_scene.parts)
    r._mask_cache = None
    together = r.isolated_masks(TOP_CAMERA, range(n))
    for i in range(n):
        r._mask_cache = None
        alone = r.isolated_masks(TOP_CAMERA, [i])[i]
        np.testing.assert_array_equal(together[i], alone)
        assert alone.sum() > 0


def test_a_render_scene_too_small_for_the_model_is_refused_not_drawn_short():
    """The renderer sizes its geom buffer from the model; were it ever too small, MuJoCo would silently leave
    geoms out of the image, so the render refuses."""
    import mujoco
    import pytest

    from binpick.sim.config import scene_config
    from binpick.sim.errors import BinpickError

    scene = make_scene(scene_config("bin-v0"))
    try:
        scene.reset(0)
        drawn = scene.renderer
        drawn.rgb(TOP_CAMERA)
        assert drawn.renderer.scene.ngeom < drawn.renderer.scene.maxgeom
        drawn.renderer.close()
        drawn.renderer = mujoco.Renderer(scene.model, height=drawn.height, width=drawn.width, max_geom=10)
        with pytest.raises(BinpickError, match="render scene is full"):
            drawn.rgb(TOP_CAMERA)
    finally:
        scene.close()
