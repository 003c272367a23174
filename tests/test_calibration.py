"""Simulated calibration recovers a known camera pose (checkerboard + cv2.calibrateHandEye)."""

import dataclasses

import pytest

from binpick.controllers.calibration import calibrate
from binpick.controllers.start_pose import make_scene
from binpick.sim.config import RandomizationConfig, scene_config


@pytest.mark.parametrize("scene_id, randomize", [
    ("bin-v0", RandomizationConfig(camera_mm=15.0, camera_deg=2.0)),  # eye-to-hand, camera knocked off its mount
    ("household-v0", RandomizationConfig()),  # eye-in-hand
])
def test_calibration_recovers_the_camera_pose(scene_id, randomize):
    scene = make_scene(dataclasses.replace(scene_config(scene_id), randomize=randomize))
    result = calibrate(scene, seed=3)
    scene.close()
    assert result.views >= 12
    assert result.reprojection_px < 0.5
    assert result.position_error_mm < 2.0 and result.rotation_error_deg < 0.2


def test_trial_with_estimated_camera_records_the_residual():
    from binpick.experiments.trials import TrialRunner, TrialSpec

    cfg = dataclasses.replace(scene_config("bin-v0"), camera_pose="estimated",
                              randomize=RandomizationConfig(camera_mm=10.0, camera_deg=1.0))
    runner = TrialRunner(TrialSpec(scene="bin-v0", scene_config=cfg, proposer="oracle", seed=0))
    row = runner.run(0)
    runner.close()
    assert row["calibration"]["position_error_mm"] < 2.0
    assert row["success"], row
