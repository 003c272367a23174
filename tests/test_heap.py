"""The heap cell (heap-v0, heap-mixed-v0): parts poured into a deep carrier settle inside it, reproducibly, and
go to sleep; one type per seed or a mix; the limits refused with the limit named."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from binpick.controllers.start_pose import make_scene
from binpick.sim.cells.heap import KLT_FLOOR_Z, KLT_RIM_Z, klt_floor_inner
from binpick.sim.config import scene_config
from binpick.sim.errors import ConfigError


def _heap(scene_id: str, parts: int, seed: int):
    scene = make_scene(scene_config(scene_id).replace(parts=parts))
    scene.reset(seed)
    return scene


def test_a_poured_heap_settles_inside_the_carrier_and_sleeps():
    scene = _heap("heap-mixed-v0", 40, 3)
    m, d = scene.model, scene.data
    assert m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
    points = np.array([scene.part_point(p) for p in scene.parts])
    half = np.array(klt_floor_inner()) / 2 + 0.01
    assert np.all(np.abs(points[:, :2] - scene.cell.pick_centre) < half)
    assert np.all((points[:, 2] > KLT_FLOOR_Z) & (points[:, 2] < KLT_RIM_Z))
    part_bodies = [p.body_id for p in scene.parts]
    assert not d.body_awake[part_bodies].any(), "a settled heap is asleep"
    assert len({p.type.name for p in scene.parts}) > 2
    tilted = [abs(scene.part_pose(p)[2, :3] @ p.type.long_axis) for p in scene.parts]
    assert np.ptp(tilted) > 0.3, "poured parts land in many orientations, not laid down"


def test_the_same_seed_pours_the_same_heap_and_another_seed_another():
    a, b, c = (_heap("heap-v0", 25, s) for s in (7, 7, 8))
    assert np.array_equal(a.data.qpos, b.data.qpos)
    assert not np.array_equal(a.data.qpos, c.data.qpos)
    assert len({p.type.name for p in a.parts}) == 1, "heap-v0 holds one type per seed"
    other_types = {_heap("heap-v0", 2, s).parts[0].type.name for s in range(6)}
    assert len(other_types) > 1


def test_only_the_heap_cell_sleeps():
    scene = make_scene(scene_config("bin-v0"))
    scene.build(0)
    assert not scene.model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP


@pytest.mark.parametrize("changes, needle", [
    ({"parts": 201}, "between 1 and 200 in the heap cell"),
    ({"part_types": ("bit_PH2L",), "parts": 60}, "it holds at most 42"),
    ({"part_types": ("cola_can",)}, "'cola_can' has no heap rest pose"),
    ({"pile": True}, "pours its parts"),
])
def test_heap_limits_are_refused_naming_the_limit(changes, needle):
    with pytest.raises(ConfigError, match=needle):
        scene_config("heap-v0").replace(**changes)


def test_other_cells_keep_their_limit_of_40_parts():
    with pytest.raises(ConfigError, match="between 1 and 40 in the tray cell"):
        scene_config("bin-v0").replace(parts=41)


def test_the_oracle_picks_from_a_heap_over_the_carrier_rim():
    """Seeded oracle trials on a 30-part heap: most succeed, and every tool path starts and ends above the rim
    (a COLLISION with the carrier's walls would say otherwise)."""
    from binpick.experiments.trials import TrialRunner, TrialSpec

    spec = TrialSpec(scene="heap-mixed-v0", scene_config=scene_config("heap-mixed-v0").replace(parts=30),
                     proposer="oracle", seed=0)
    runner = TrialRunner(spec)
    rows = [runner.run(i) for i in range(3)]
    runner.close()
    assert sum(r["success"] for r in rows) >= 2, [(r["outcome"], r["reason"]) for r in rows]
    assert not [r for r in rows if r["outcome"] == "COLLISION"]


def test_an_approach_beyond_the_tilt_limit_is_refused_naming_it():
    from binpick.detector.candidates import GraspCandidate

    tilted = (np.sin(np.radians(40)), 0.0, -np.cos(np.radians(40)))
    with pytest.raises(ConfigError, match="40.0 degrees from straight down; at most 30"):
        GraspCandidate(u=1.0, v=1.0, angle=0.0, width_px=5.0, score=1.0, approach=tilted)
    with pytest.raises(ConfigError, match="max_tilt_deg must be 0-30"):
        scene_config("heap-v0").replace(max_tilt_deg=45.0)
    with pytest.raises(ConfigError, match="suction"):
        scene_config("bags-v0").replace(max_tilt_deg=10.0)


def _lifted(scene_id: str, approach):
    from binpick.controllers.attempt import perceive
    from binpick.detector.lifting import lift
    from binpick.detector.oracle import OracleProposer

    scene = _heap(scene_id, 20, 2) if scene_id.startswith("heap") else make_scene(scene_config(scene_id))
    if not scene_id.startswith("heap"):
        scene.reset(2)
    best = perceive(scene, OracleProposer()).candidates[0]
    import dataclasses

    return scene, lift(dataclasses.replace(best, approach=approach), perceive(scene, OracleProposer()).observation)


def test_a_tilted_approach_is_lifted_along_itself_where_the_cell_allows_it_and_straight_down_where_not():
    a = np.array([np.sin(np.radians(20)), 0.0, -np.cos(np.radians(20))])
    _, grasp = _lifted("heap-mixed-v0", tuple(a))
    T = grasp.T_world_grasp
    assert np.allclose(T[:3, 2], a, atol=1e-9) and abs(T[:3, 0] @ a) < 1e-9  # tool z along it, jaw square to it
    _, flat = _lifted("bin-v0", tuple(a))  # a flat tray's cell allows no tilt (max_tilt_deg 0)
    assert np.allclose(flat.T_world_grasp[:3, 2], [0.0, 0.0, -1.0])


def test_an_arm_pose_into_the_carrier_wall_is_not_clear_and_the_home_pose_is():
    """The check the executor halves a tilt by: the arm at a pose, against the cell's fixed geometry."""
    from binpick.controllers.checks import ContactMap
    from binpick.controllers.ik import ArmIK
    from binpick.sim.cells.heap import KLT_RIM_INNER, KLT_RIM_Z
    from binpick.sim.poses import tool_down_pose

    scene = _heap("heap-v0", 10, 0)
    contacts, ik = ContactMap(scene), ArmIK()
    assert contacts.arm_clear(scene.start_qpos)
    on_wall = np.array([scene.cell.pick_centre[0] - KLT_RIM_INNER[0] / 2, 0.0, KLT_RIM_Z - 0.01])
    res = ik.solve(tool_down_pose(on_wall, np.pi / 2), scene.start_qpos)
    assert res.converged and not contacts.arm_clear(res.q)
    before = scene.data.qpos.copy()
    contacts.arm_clear(res.q)
    assert np.array_equal(scene.data.qpos, before), "the check leaves the simulation as it was"


def test_the_oracle_approaches_a_tilted_pin_square_to_its_axis():
    from binpick.detector.oracle import part_approach

    scene = make_scene(scene_config("heap-v0").replace(parts=100, part_types=("pin_4x20",)))
    scene.reset(1)
    tilted = []
    for p in scene.parts:
        a = part_approach(scene, p.index, 30.0)
        axis = scene.part_pose(p)[:3, :3] @ p.type.long_axis
        if a is not None:
            tilted.append(a)
            assert abs(a @ axis) < 1e-6 or np.degrees(np.arcsin(abs(axis[2]))) > 30.0  # square, unless clipped
    assert len(tilted) >= 3, "some pins of a poured heap lie tilted"


def test_a_washer_lying_on_another_is_stacked_and_the_one_beneath_is_not():
    from binpick.detector.oracle import stacked_parts

    scene = make_scene(scene_config("heap-v0").replace(parts=3, part_types=("washer_M10",)))
    scene.build(0)
    centre = scene.cell.pick_centre
    scene.place_part(0, centre, 0.0)
    scene.place_part(1, centre + [0.001, 0.0], 0.0, drop=0.0025)  # on top of washer 0 (2 mm thick)
    scene.place_part(2, centre + [0.08, 0.0], 0.0)  # apart
    scene.settle()
    assert stacked_parts(scene) == {1}


def test_the_oracle_turns_to_another_part_when_the_one_it_proposed_is_still_in_place():
    from binpick.controllers.attempt import perceive
    from binpick.detector.oracle import OracleProposer

    scene = _heap("heap-mixed-v0", 8, 4)
    oracle = OracleProposer()
    oracle.reset(1)
    first = perceive(scene, oracle).candidates[0].instance
    again = perceive(scene, oracle).candidates[0].instance  # nothing moved: the attempt on `first` failed
    assert again != first
    oracle.reset(1)  # a new scene forgets
    assert perceive(scene, oracle).candidates[0].instance == first


def test_the_box_stage_ranks_down_a_heap_grasp_whose_fingertips_would_stay_above_the_part():
    import dataclasses

    from binpick.detector.box_grasps import BLOCKED_FACTOR, box_grasps
    from binpick.detector.lifting import lift
    from binpick.sim.observation import capture

    scene = make_scene(scene_config("heap-v0").replace(parts=60, part_types=("washer_M10",)))
    scene.reset(2)
    observation, truth, _ = capture(scene)
    assert observation.heap  # the cell tells its proposers that its parts lie heaped
    # the washers lying flat and in full view (one on another hides part of it; one on edge is gripped higher)
    labels = [lab for lab in truth.labels if lab.box is not None and lab.visibility > 0.9 and lab.free_jaw]
    boxes = np.array([lab.box for lab in labels], dtype=float)
    centre_z = np.array([lab.grasp_point_world[2] for lab in labels])

    def tips_above(frame) -> tuple[int, int]:
        """(grasps ranked free, of them those whose fingertips stay 0.5 mm or more above the washer's centre)"""
        free = [c for c in box_grasps(frame, boxes, np.ones(len(labels)), [lab.class_id for lab in labels])
                if c.score > BLOCKED_FACTOR]
        label_of = [int(np.argmin(np.abs(boxes - np.array(c.box)).sum(axis=1))) for c in free]
        tips_z = [lift(c, frame).T_world_grasp[2, 3] for c in free]
        return len(free), sum(z > centre_z[i] + 0.0005 for z, i in zip(tips_z, label_of, strict=True))

    free, high = tips_above(observation)
    assert free >= 3 and high == 0
    assert tips_above(dataclasses.replace(observation, heap=False))[1] > 0  # the flat rule lets such grasps through


def test_the_classical_proposer_splits_a_heap_into_single_parts_at_its_depth_steps():
    import dataclasses

    from binpick.detector.classical_proposer import ClassicalProposer
    from binpick.sim.observation import capture

    scene = make_scene(scene_config("heap-v0").replace(parts=60, part_types=("washer_M10",)))
    scene.reset(2)
    observation, truth, _ = capture(scene)

    def top_purity(frame) -> tuple[int, float]:
        """(candidates, median over the first five of the share of their box's part pixels that one part holds)"""
        candidates = ClassicalProposer().propose(frame)
        shares = []
        for c in candidates[:5]:
            x0, y0, x1, y1 = c.box
            ids = truth.seg[y0:y1, x0:x1]
            ids = ids[ids >= 0]
            shares.append(np.bincount(ids).max() / ids.size if ids.size else 0.0)
        return len(candidates), float(np.median(shares))

    n_heap, purity_heap = top_purity(observation)
    n_flat, purity_flat = top_purity(dataclasses.replace(observation, heap=False))
    assert n_heap >= 2 * n_flat  # touching parts: one blob each, not one blob for many
    assert purity_heap > 0.7 > 0.5 > purity_flat


def test_in_a_heap_a_grasp_whose_palm_would_meet_the_carrier_wall_ranks_below_a_free_one():
    from binpick.detector.classical_proposer import ClassicalProposer
    from binpick.sim.observation import capture

    scene = make_scene(scene_config("heap-v0").replace(parts=2, part_types=("washer_M10",)))
    scene.build(0)
    centre = np.asarray(scene.cell.pick_centre, dtype=float)
    by_wall = centre + [klt_floor_inner()[0] / 2 - 0.012, 0.0]  # its rim 2 mm from the wall's foot
    scene.place_part(0, by_wall, 0.0)
    scene.place_part(1, centre, 0.0)
    scene.settle()
    observation, truth, _ = capture(scene)
    first, second = ClassicalProposer().propose(observation)[:2]
    distance_px = {lab.instance: np.linalg.norm(lab.center_uv - [first.u, first.v]) for lab in truth.labels}
    assert min(distance_px, key=distance_px.get) == 1, "the free washer comes first"
    assert second.score < 0.5 < first.score  # the one by the wall scores a fifth: the palm would meet the wall
