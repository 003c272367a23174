"""Every outcome the judge can give, produced by a hand-made grasp or scene on real MuJoCo.

A judge that always said SUCCESS (or always the same failure) fails this file."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from binpick.controllers.attempt import Perception, act, perceive
from binpick.controllers.executor import ExecutorConfig, GraspExecutor
from binpick.controllers.ik import ArmIK
from binpick.controllers.judge import Outcome, TrialRow
from binpick.controllers.start_pose import make_scene
from binpick.detector.candidates import GraspCandidate, GraspPose
from binpick.detector.oracle import OracleProposer
from binpick.sim.camera import project
from binpick.sim.catalog import CLASS_NAMES, part_type
from binpick.sim.cells.base import PlaceTarget
from binpick.sim.config import scene_config
from binpick.sim.errors import SimulationInvalid
from binpick.sim.observation import capture
from binpick.sim.poses import tool_down_pose
from binpick.sim.scene import Scene
from binpick.sim.sensor_config import SENSOR_PRESETS

IDEAL = SENSOR_PRESETS["ideal"]


def _scene(scene_id: str, seed: int, **changes) -> Scene:
    scene = make_scene(scene_config(scene_id).replace(sensor=IDEAL, **changes))
    scene.reset(seed)
    return scene


def _attempt(scene: Scene, candidates: list[GraspCandidate], calibration=None,
             config: ExecutorConfig | None = None) -> TrialRow:
    obs, truth, _ = capture(scene, calibration=calibration)
    executor = GraspExecutor(scene, ArmIK(robot=scene.config.robot), config or ExecutorConfig())
    return act(scene, executor, Perception(obs, truth, candidates, 0.0), TrialRow(), calibration is not None)


def _oracle_best(scene: Scene, calibration=None) -> GraspCandidate:
    oracle = OracleProposer()
    oracle.reset(0)
    return perceive(scene, oracle, calibration).candidates[0]


def _pixel(scene: Scene, point) -> tuple[float, float]:
    frame = scene.observe()
    uv, _ = project(np.asarray(point, float)[None], frame.K, frame.T_world_camera)
    return float(uv[0, 0]), float(uv[0, 1])


@pytest.fixture()
def tray():
    scene = _scene("bin-v0", 5, parts=2, part_types=("pin_6x24",))
    scene.place_part(0, (0.40, -0.04), 0.0)
    scene.place_part(1, (0.50, 0.05), 0.3)
    scene.settle()
    yield scene
    scene.close()


def test_oracle_grasp_is_a_success(tray):
    row = _attempt(tray, [_oracle_best(tray)])
    assert row.outcome == "SUCCESS" and row.success and row.phase == "PLACE", row


def test_no_candidate_is_no_detection(tray):
    row = _attempt(tray, [])
    assert row.outcome == "NO_DETECTION" and not row.success


def test_grasp_at_the_empty_floor_is_missed(tray):
    u, v = _pixel(tray, (0.54, -0.07, tray.cell.floor_z))
    row = _attempt(tray, [GraspCandidate(u=u, v=v, angle=0.0, width_px=12.0, score=1.0)])
    assert row.outcome == "MISSED" and row.target_instance is None, row


def test_the_neighbour_of_the_intended_part_is_wrong_part(tray):
    best = _oracle_best(tray)
    other = 1 - best.instance
    row = _attempt(tray, [dataclasses.replace(_oracle_best(tray), instance=other)])
    assert row.outcome == "WRONG_PART", row


def test_off_centre_grasp_slips_or_is_a_centre_offset(tray):
    best = _oracle_best(tray)
    shift = 2.0 * best.width_px  # along the jaw, past the part's edge: one finger on it at most
    row = _attempt(tray, [dataclasses.replace(best, u=best.u + shift * np.cos(best.angle),
                                              v=best.v + shift * np.sin(best.angle))])
    assert row.outcome in ("SLIP", "CENTER_OFFSET"), row


def test_fingers_into_the_tray_wall_is_a_collision(tray):
    executor = GraspExecutor(tray, ArmIK(robot="ur5e"))
    wall = np.array([tray.cell.pick_centre[0] + tray.config.tray_size[0] / 2 + 0.002, 0.0, tray.cell.floor_z + 0.002])
    attempt = executor.execute(GraspPose(T_world_grasp=tool_down_pose(wall, np.pi / 2), width_m=0.006), None)
    assert attempt.outcome is Outcome.COLLISION, attempt
    robot_side, wall_side = attempt.reason.split(" touched ")
    assert executor.contacts.robot_geom[tray.model.geom(robot_side).id], attempt.reason  # the robot's named first
    assert wall_side.startswith("tray_wall"), attempt.reason


def _contacts_by_definition(contacts, d) -> tuple[bool, set[int]]:
    """(whether the robot touches the workcell, the parts both fingers touch), read off the contact list one
    contact at a time: what ContactMap's per-step checks must agree with."""
    collision, left, right = False, set(), set()
    for a, b in d.contact.geom[: d.ncon].tolist():
        if a < 0 or b < 0:
            continue
        collision |= bool(contacts.collides[a, b] or contacts.collides[b, a])
        for finger, other in ((a, b), (b, a)):
            part = int(contacts.part_of_geom[other])
            if part >= 0 and contacts.left_geom[finger]:
                left.add(part)
            if part >= 0 and contacts.right_geom[finger]:
                right.add(part)
    return collision, left & right


def test_the_per_step_contact_checks_agree_with_their_definition(tray):
    executor = GraspExecutor(tray, ArmIK(robot="ur5e"))
    seen = []

    def compare():
        collision, pinched = _contacts_by_definition(executor.contacts, tray.data)
        assert not collision  # check_collision let this step pass
        assert executor.contacts.pinched() == pinched
        seen.append(pinched)

    obs, truth, _ = capture(tray)
    row = act(tray, executor, Perception(obs, truth, [_oracle_best(tray)], 0.0), TrialRow(), on_step=compare)
    assert row.outcome == "SUCCESS", row
    assert any(seen) and not all(seen)  # the part was held for some steps, not for all


def test_out_of_reach_pose_is_unreachable_and_an_impossible_one_ik_fail(tray):
    executor = GraspExecutor(tray, ArmIK(robot="ur5e"))
    far = executor.execute(GraspPose(T_world_grasp=tool_down_pose(np.array([1.2, 0.0, 0.05]), 0.0), width_m=0.006),
                           None)
    assert far.outcome is Outcome.UNREACHABLE, far
    # Inside the workspace box, beyond the arm's reach with the tool pointing down: no IK solution.
    stretched = executor.execute(GraspPose(T_world_grasp=tool_down_pose(np.array([0.84, 0.0, 0.55]), 0.0),
                                           width_m=0.006), None)
    assert stretched.outcome is Outcome.IK_FAIL, stretched


def test_a_phase_past_its_time_limit_is_a_timeout(tray):
    row = _attempt(tray, [_oracle_best(tray)], config=ExecutorConfig(phase_timeout_s=0.05))
    assert row.outcome == "TIMEOUT", row


def test_release_outside_the_bin_is_a_place_fail(tray):
    tray.cell.place_target = lambda scene, part, class_name: PlaceTarget(xy=np.array([0.15, -0.25]), release_z=0.10)
    row = _attempt(tray, [_oracle_best(tray)])
    assert row.outcome == "PLACE_FAIL", row


def test_lifting_an_occluder_is_wrong_part():
    scene = _scene("bin-v0", 2, parts=1, clutter=1, part_types=("pin_6x24",))
    try:
        scene.place_part(0, (0.40, -0.05), 0.0)
        body = scene.clutter_body_ids[0]
        adr = scene.model.jnt_qposadr[scene.model.body_jntadr[body]]
        scene.data.qpos[adr:adr + 7] = [0.50, 0.05, scene.cell.floor_z + 0.003, 1, 0, 0, 0]
        mujoco.mj_forward(scene.model, scene.data)
        scene.settle()
        xy = scene.data.xpos[body]
        geom = scene.model.body_geomadr[body]
        along = scene.data.geom_xmat[geom].reshape(3, 3)[:, 2 if scene.model.geom_type[geom] == 3 else 0]
        # The jaw across the occluder's long axis, at its centre; the intended part is the pin.
        u, v = _pixel(scene, (xy[0], xy[1], scene.cell.floor_z + 0.002))
        u2, v2 = _pixel(scene, (xy[0] + 0.01 * along[0], xy[1] + 0.01 * along[1], scene.cell.floor_z + 0.002))
        angle = float(np.arctan2(v2 - v, u2 - u) + np.pi / 2)
        row = _attempt(scene, [GraspCandidate(u=u, v=v, angle=angle, width_px=10.0, score=1.0, instance=0)])
    finally:
        scene.close()
    assert row.outcome == "WRONG_PART" and "occluder" in row.reason, row


def test_knocked_camera_is_a_calibration_failure(tray):
    """The cell believes the camera where it was before a 15 mm knock: the oracle picks its pixel with the
    true camera, the grasp is lifted with the believed one, misses, and the judge names the cause."""
    true = tray.observe()
    believed = true.T_world_camera.copy()
    believed[:3, 3] += [0.0, 0.015, 0.0]
    estimate = dataclasses.make_dataclass("Estimate", ["K", "T_world_camera"])(true.K, believed)
    obs, _, _ = capture(tray, calibration=estimate)
    np.testing.assert_array_equal(obs.T_world_camera, believed)  # the estimate reaches the proposer's view
    row = _attempt(tray, [_oracle_best(tray, estimate)], calibration=estimate)
    assert row.outcome == "CALIBRATION", row


def test_blow_up_is_sim_invalid_while_settling_and_during_the_attempt(tray):
    best = _oracle_best(tray)
    dof = tray.model.body_dofadr[tray.parts[1].body_id]
    tray.data.qvel[dof:dof + 3] = 1e12
    row = _attempt(tray, [best])
    assert row.outcome == "SIM_INVALID", row
    scene = make_scene(scene_config("bin-v0").replace(sensor=IDEAL, parts=2))
    try:
        scene.build(3)
        scene.data.qvel[scene.model.body_dofadr[scene.parts[0].body_id]] = 1e12
        with pytest.raises(SimulationInvalid, match="settling"):
            scene.settle()
    finally:
        scene.close()


def _bits_scene(wanted: bool) -> Scene:
    """bits-v0 with one bit of a type the task picks (wanted) or skips, static belt."""
    cell = Scene(scene_config("bits-v0")).cell
    types = [t for t in scene_config("bits-v0").part_types if cell.wants(part_type(t).class_name) == wanted]
    return _scene("bits-v0", 1, part_types=types[:1])


@pytest.mark.parametrize("wanted", [True, False])
def test_skip_calls(wanted):
    scene = _bits_scene(wanted)
    try:
        best = _oracle_best(scene)
        skip_class = next(i for i, c in enumerate(CLASS_NAMES) if c.startswith("bit_") and not scene.cell.wants(c))
        row = _attempt(scene, [dataclasses.replace(best, class_id=skip_class)])
    finally:
        scene.close()
    assert row.skip_called
    assert (row.outcome, row.success) == (("WRONG_SKIP", False) if wanted else ("SKIPPED", True)), row


def test_every_outcome_has_a_test_here():
    """The outcomes above, named: a new outcome needs a test that produces it."""
    source = open(__file__).read()
    assert all(f'"{o.value}"' in source or f"Outcome.{o.value}" in source for o in Outcome)
