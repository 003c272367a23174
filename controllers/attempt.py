"""The one attempt path of `binpick trials` and the Gymnasium env: observe -> propose -> lift -> execute
-> judge.

`perceive` renders the scene's camera once (or takes a capture already shown to an agent) and asks the
proposer (only a privileged one sees the truth); `act` lifts the best candidate from the observation
alone, executes it and judges the outcome against the truth (controllers/judge.py), filling one TrialRow.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from binpick.controllers.executor import GraspExecutor
from binpick.controllers.judge import Outcome, Phase, TrialRow, intended_part, judge_skip, refine_failure
from binpick.detector.candidates import GraspCandidate
from binpick.detector.lifting import lift
from binpick.detector.proposer import is_privileged, propose
from binpick.sim.catalog import CLASS_NAMES
from binpick.sim.errors import NoDepthError
from binpick.sim.observation import Observation, Truth, capture


@dataclass(frozen=True)
class Perception:
    """One observation, its truth, and what the proposer made of it (best first).  detect_s: s."""

    observation: Observation
    truth: Truth
    candidates: list[GraspCandidate]
    detect_s: float


def perceive(scene, proposer, calibration=None, captured: tuple[Observation, Truth] | None = None,
             labels: bool = True) -> Perception:
    """Observe the scene's camera (the calibration estimate as the observation's camera, where given) and
    ask the proposer.  labels: False: the truth without part labels (sim.observation.capture), for a proposer
    that is not privileged (the oracle proposes from them)."""
    obs, truth = captured if captured is not None else \
        capture(scene, calibration=calibration, labels=labels or is_privileged(proposer))[:2]
    t0 = time.perf_counter()
    candidates = propose(proposer, obs, truth)
    return Perception(obs, truth, candidates, time.perf_counter() - t0)


def class_name(class_id: int) -> str | None:
    return CLASS_NAMES[class_id] if 0 <= class_id < len(CLASS_NAMES) else None


def _calibration_shift(candidate, perception: Perception, grasp, tool: str) -> float | None:
    """How far the grasp lifted with the observation's (estimated) camera lies from the one the true camera
    gives, m."""
    true_view = dataclasses.replace(perception.observation, K=perception.truth.K,
                                    T_world_camera=perception.truth.T_world_camera)
    try:
        true_grasp = lift(candidate, true_view, tool=tool)
    except NoDepthError:
        return None
    return float(np.linalg.norm(true_grasp.T_world_grasp[:3, 3] - grasp.T_world_grasp[:3, 3]))


def act(scene, executor: GraspExecutor, perception: Perception, row: TrialRow, estimated: bool = False,
        on_step=None) -> TrialRow:
    """Execute the best candidate of `perception` and judge it into `row` (returned).  estimated: the
    observation carries a calibration estimate (a failure it caused is CALIBRATION)."""
    obs, truth, candidates = perception.observation, perception.truth, perception.candidates
    labels = {lab.instance: lab for lab in truth.labels}
    row.n_candidates, row.detect_s = len(candidates), perception.detect_s
    row.visible_classes = sorted(lab.class_name for lab in truth.labels if lab.box is not None)
    row.phase = Phase.PREGRASP.value
    if not candidates:
        row.judged(Outcome.NO_DETECTION, "no grasp candidate")
        return row
    best = candidates[0]
    target = intended_part(best, truth)
    label = labels.get(target)
    seen_class = class_name(best.class_id)
    row.candidate = {"u": best.u, "v": best.v, "angle": best.angle, "width_px": best.width_px, "score": best.score}
    row.target_instance, row.detected_class = target, seen_class
    if label is not None:
        row.target_type, row.target_class, row.target_visibility = label.type_name, label.class_name, label.visibility
        row.center_error_px = float(np.hypot(best.u - label.center_uv[0], best.v - label.center_uv[1]))
        row.center_error_mm = 1000 * row.center_error_px * label.center_depth / truth.K[0, 0]
    if not scene.cell.wants(seen_class):
        row.skip_called = True
        row.judged(*judge_skip(label, scene.cell.wants))
        return row
    try:
        grasp = lift(best, obs, tool=scene.tool)
    except NoDepthError as e:
        row.judged(Outcome.MISSED, str(e))
        return row
    executor.on_step = on_step
    v = obs.belt_velocity if obs.belt_velocity is not None else np.zeros(3)
    attempt = executor.execute(grasp, target, surface_velocity=v, t_observed=obs.time, place_class=seen_class)
    shift = _calibration_shift(best, perception, grasp, scene.tool) if estimated else None
    row.judged(*refine_failure(attempt.outcome, attempt.reason, label, row.center_error_mm, shift))
    row.phase = attempt.phase.value
    row.lifted_instances = attempt.lifted_instances
    row.phase_s = {k: round(v, 4) for k, v in attempt.phase_s.items()}
    row.grip_width_m = attempt.grip_width_m
    row.tilt_deg = attempt.tilt_deg
    row.sim_s = float(sum(attempt.phase_s.values()))
    return row
