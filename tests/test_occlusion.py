"""SceneConfig.occlusion: strips hide the asked share of each part's visible pixels, are seen in the labels, and
leave the physics and the depth image exactly as they were."""

import mujoco
import numpy as np
import pytest

from binpick.sim.config import scene_config
from binpick.sim.errors import ConfigError
from binpick.sim.labels import ground_truth
from binpick.sim.scene import Scene


def _scene(scene_id: str, seed: int, **changes) -> Scene:
    scene = Scene(scene_config(scene_id).replace(**changes))
    scene.reset(seed)
    return scene


@pytest.mark.parametrize("share", [0.3, 0.6])
def test_strips_hide_the_asked_share_of_each_part(share):
    plain, occluded = _scene("bin-v0", 4), _scene("bin-v0", 4, occlusion=share)
    try:
        drawn = occluded.draws["occlusion"]
        assert drawn["parts"] == len(occluded.parts)
        assert abs(drawn["hidden_mean"] - share) < 0.02
        seg_plain, seg_occluded = plain.renderer.segmentation(plain.camera), occluded.renderer.segmentation(
            occluded.camera)
        for part in occluded.parts:  # a sparse tray: each part hidden by its own strip only
            hidden = 1.0 - (seg_occluded == part.index).sum() / (seg_plain == part.index).sum()
            assert abs(hidden - share) < 0.03, (part.index, hidden)
        labels_plain = ground_truth(plain, plain.observe(), plain.camera)
        labels_occluded = ground_truth(occluded, occluded.observe(), occluded.camera)
        more_hidden = np.mean([b.occlusion - a.occlusion for a, b in zip(labels_plain, labels_occluded, strict=True)])
        assert share - 0.08 < more_hidden < share + 0.08  # the labels count the hidden pixels as occluded
    finally:
        plain.close()
        occluded.close()


def test_strips_leave_the_physics_and_the_depth_unchanged():
    plain, occluded = _scene("bin-dense-v0", 2), _scene("bin-dense-v0", 2, occlusion=0.3)
    try:
        assert occluded.data.time == plain.data.time
        np.testing.assert_array_equal(occluded.data.qpos, plain.data.qpos)
        assert occluded.model.nbody == plain.model.nbody
        np.testing.assert_array_equal(occluded.model.body_mass, plain.model.body_mass)
        # S0's occlusion is of the image: the depth camera does not see the strips, the colour camera does
        mujoco.mj_forward(plain.model, plain.data)  # as place_occluders did: positions of the settled qpos
        np.testing.assert_array_equal(occluded.renderer.depth(occluded.camera), plain.renderer.depth(plain.camera))
        assert (occluded.renderer.rgb(occluded.camera) != plain.renderer.rgb(plain.camera)).any(axis=2).mean() > 0.01
    finally:
        plain.close()
        occluded.close()


def test_the_same_seed_places_the_same_strips():
    a, b = _scene("bin-dense-v0", 7, occlusion=0.3), _scene("bin-dense-v0", 7, occlusion=0.3)
    try:
        assert a.draws["occlusion"] == b.draws["occlusion"]
        np.testing.assert_array_equal(a.observe().rgb, b.observe().rgb)
    finally:
        a.close()
        b.close()


def test_no_occlusion_keeps_the_recorded_config():
    config = scene_config("bin-v0")
    assert "occlusion" not in config.to_dict()
    assert config.replace(occlusion=0.3).to_dict()["occlusion"] == 0.3


@pytest.mark.parametrize("scene_id, share, fragment", [
    ("bin-v0", 0.95, "occlusion must be 0-0.9"),
    ("bin-v0", -0.1, "occlusion must be 0-0.9"),
    ("bags-v0", 0.3, "wash bags are soft"),
])
def test_bad_occlusion_is_refused(scene_id, share, fragment):
    with pytest.raises(ConfigError, match=fragment):
        scene_config(scene_id).replace(occlusion=share)


@pytest.mark.parametrize("scene_id,changes", [("bin-dense-v0", {}), ("heap-v0", {}),
                                               ("bin-v0", {"occlusion": 0.5})])
def test_one_pass_depth_and_segmentation_are_the_two_passes_bit_for_bit(scene_id, changes):
    """A frame's depth and segmentation share one render where the scene has no strips; with strips (which the
    depth camera does not see) they are two passes, and either way they are exactly the separate passes'."""
    scene = _scene(scene_id, 2, **changes)
    try:
        r = scene.renderer
        assert r._one_pass is not bool(changes)
        depth, seg = r.depth_and_segmentation(scene.camera)
        np.testing.assert_array_equal(depth, r.depth(scene.camera))
        np.testing.assert_array_equal(seg, r.segmentation(scene.camera))
        assert (seg >= 0).sum() > 100  # parts are seen
    finally:
        scene.close()
