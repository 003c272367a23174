"""The trial harness: one seeded scene, one perception, one attempt, one result row.

A trial: reset the scene from the trial seed, settle, observe the top camera, ask the
proposer, lift its best candidate to a world grasp, execute it, and judge the outcome
against ground truth.  Rows are appended to attempts.jsonl as trials finish, so a
killed run loses at most the trials in flight and `resume` carries on.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from controllers.calibration import calibrate
from controllers.executor import GraspExecutor
from controllers.ik import ArmIK
from controllers.outcome import Outcome
from detector.lifting import lift
from detector.proposer import describe, make_proposer
from experiments import results
from experiments.metrics import format_table, summarize
from experiments.video import TrialVideo
from sim.catalog import CLASS_NAMES
from sim.config import SceneConfig
from sim.labels import ground_truth
from sim.scene import Scene


@dataclass(frozen=True, kw_only=True)
class TrialSpec:
    """What a run measures.  proposer_args: keyword arguments of the proposer."""

    scene: str
    scene_config: SceneConfig
    proposer: str
    proposer_args: dict = field(default_factory=dict)
    seed: int = 0

    def __post_init__(self) -> None:
        make_proposer(self.proposer, **self.proposer_args)  # validates name and arguments
        Scene(self.scene_config).sample_layout(np.random.default_rng(0))  # the parts fit (else a clear error)

    def trial_seed(self, index: int) -> int:
        """Seed of trial `index`, derived from the run seed (independent streams)."""
        return int(np.random.SeedSequence([self.seed, index]).generate_state(1)[0])

    def to_dict(self) -> dict:
        return {"scene": self.scene, "scene_config": self.scene_config.to_dict(), "proposer": self.proposer,
                "proposer_args": self.proposer_args, "seed": self.seed}


class TrialRunner:
    """Holds one scene, one IK solver and one proposer; runs trials one after another."""

    def __init__(self, spec: TrialSpec) -> None:
        self.spec = spec
        self.scene = Scene(spec.scene_config)
        self.ik = ArmIK(robot=spec.scene_config.robot)
        self.proposer = make_proposer(spec.proposer, **spec.proposer_args)

    def run(self, index: int, video: Path | None = None) -> dict:
        """One trial; `video`: write an MP4 of the attempt from the view camera there."""
        t0 = time.perf_counter()
        seed = self.spec.trial_seed(index)
        scene = self.scene
        calibration = calibrate(scene, seed) if scene.config.camera_pose == "estimated" else None
        scene.reset(seed)
        self.proposer.reset(scene)
        frame = scene.observe()  # the true camera: ground truth is judged with it
        seen = frame if calibration is None else dataclasses.replace(frame, K=calibration.K,
                                                                     T_world_camera=calibration.T_world_camera)
        t_detect = time.perf_counter()
        candidates = self.proposer.propose(seen)
        detect_s = time.perf_counter() - t_detect
        row = {"trial": index, "seed": seed, "scene": self.spec.scene, "proposer": self.spec.proposer,
               "n_candidates": len(candidates), "detect_s": detect_s}
        if calibration is not None:
            row["calibration"] = calibration.to_dict()
        labels = ground_truth(scene, frame, scene.camera)
        row["visible_classes"] = sorted(lab.class_name for lab in labels if lab.box is not None)
        if not candidates:
            wanted = [lab for lab in labels if lab.box is not None and scene.cell.wants(lab.class_name)]
            outcome = Outcome.MISSED if wanted else Outcome.SKIPPED
            row.update(outcome=outcome.value, reason="no grasp candidate", success=outcome.is_success,
                       target_type=None, target_class=None, center_error_px=None, center_error_mm=None)
        else:
            best = candidates[0]
            target = self._intended_part(best, frame, labels)
            if target is not None:
                row["jitter_px"] = self._jitter(scene, seen, calibration, best, target, labels)
            label = labels[target] if target is not None else None
            err_px = float(np.hypot(best.u - label.center_uv[0], best.v - label.center_uv[1])) if label else None
            err_mm = 1000 * err_px * label.center_depth / frame.K[0, 0] if label else None
            seen_class = CLASS_NAMES[best.class_id] if 0 <= best.class_id < len(CLASS_NAMES) else None
            attempt = None
            if not scene.cell.wants(seen_class):
                wanted = label is not None and scene.cell.wants(label.class_name)
                outcome = Outcome.WRONG_SKIP if wanted else Outcome.SKIPPED
                row.update(outcome=outcome.value, phase="PREGRASP",
                           reason=f"detected {seen_class}, which the task does not pick")
            else:
                try:
                    grasp = lift(best, seen, tool=scene.tool)
                except ValueError as e:
                    row.update(outcome=Outcome.MISSED.value, reason=str(e), phase="PREGRASP")
                else:
                    executor = GraspExecutor(scene, self.ik)
                    recorder = TrialVideo(scene, video) if video is not None else None
                    executor.on_step = recorder
                    try:
                        attempt = executor.execute(grasp, target, surface_velocity=scene.cell.surface_velocity(),
                                                   t_observed=frame.time, place_class=seen_class)
                    finally:
                        if recorder is not None:
                            recorder.close()
                    outcome, reason = attempt.outcome, attempt.reason
                    if outcome is Outcome.MISSED and label and err_mm is not None and err_mm > 500 * label.width_m:
                        outcome = Outcome.CENTER_OFFSET
                        reason = f"proposed centre {err_mm:.1f} mm off the part ({reason})"
                    if calibration is not None and not outcome.is_success:
                        shift = self._calibration_shift(best, frame, grasp, scene.tool)
                        if shift is not None and shift > CALIBRATION_SHIFT_M:
                            outcome = Outcome.CALIBRATION
                            reason = f"the estimated camera pose moved the grasp {1000 * shift:.1f} mm ({reason})"
                    row.update(attempt.to_dict(), outcome=outcome.value, reason=reason)
            row.update(
                success=Outcome(row["outcome"]).is_success,
                target_instance=target,
                target_type=label.type_name if label else None,
                target_class=label.class_name if label else None,
                detected_class=seen_class,
                target_visibility=label.visibility if label else None,
                center_error_px=err_px, center_error_mm=err_mm,
                candidate={"u": best.u, "v": best.v, "angle": best.angle, "width_px": best.width_px,
                           "score": best.score},
            )
            if attempt is not None:
                row["sim_s"] = float(sum(attempt.phase_s.values()))
        row["wall_s"] = time.perf_counter() - t0
        return row

    def _jitter(self, scene, seen, calibration, best, target: int, labels) -> list[float] | None:
        """Frame-to-frame jitter of the predicted centre of the target part, px (DESIGN.md): over
        JITTER_FRAMES consecutive 30 Hz frames, |change of the prediction - true motion|.  Only where
        parts move (a running belt) or the sensor is noisy; the simulation and the sensor's random state
        are restored afterwards, so the attempt is the one it would have been."""
        moving = bool(np.linalg.norm(scene.cell.surface_velocity()) > 0)
        if not (moving or scene.config.sensor.active):
            return None
        m, d = scene.model, scene.data
        state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, state_spec))
        mujoco.mj_getState(m, d, state, state_spec)
        sensor_state = scene.sensor_rng.bit_generator.state
        predicted = [np.array([best.u, best.v])]
        true = [labels[target].center_uv]
        steps = max(1, int(round(1.0 / 30.0 / m.opt.timestep)))
        try:
            for _ in range(JITTER_FRAMES - 1):
                for _ in range(steps):
                    mujoco.mj_step(m, d)
                frame = scene.observe()
                later = frame if calibration is None else dataclasses.replace(
                    frame, K=calibration.K, T_world_camera=calibration.T_world_camera)
                centre = ground_truth(scene, frame, scene.camera)[target].center_uv
                near = [np.array([c.u, c.v]) for c in self.proposer.propose(later)]
                near = [p for p in near if np.linalg.norm(p - centre) < JITTER_MATCH_PX]
                predicted.append(min(near, key=lambda p: np.linalg.norm(p - centre)) if near else None)
                true.append(centre)
        finally:
            mujoco.mj_setState(m, d, state, state_spec)
            mujoco.mj_forward(m, d)
            scene.sensor_rng.bit_generator.state = sensor_state
        return [float(np.linalg.norm((predicted[k] - predicted[k - 1]) - (true[k] - true[k - 1])))
                for k in range(1, len(true)) if predicted[k] is not None and predicted[k - 1] is not None]

    @staticmethod
    def _calibration_shift(candidate, true_frame, grasp, tool: str) -> float | None:
        """How far the grasp lifted with the estimated camera lies from the one the true camera gives, m."""
        try:
            true_grasp = lift(candidate, true_frame, tool=tool)
        except ValueError:
            return None
        return float(np.linalg.norm(true_grasp.T_world_grasp[:3, 3] - grasp.T_world_grasp[:3, 3]))

    @staticmethod
    def _intended_part(candidate, frame, labels) -> int | None:
        """The part the candidate points at: the instance under its centre, else the nearest centre."""
        if candidate.instance is not None:
            return candidate.instance
        H, W = frame.shape
        u, v = int(round(candidate.u)), int(round(candidate.v))
        if 0 <= u < W and 0 <= v < H and frame.seg[v, u] >= 0:
            return int(frame.seg[v, u])
        seen = [lab for lab in labels if lab.box is not None]
        if not seen:
            return None
        return min(seen, key=lambda lab: np.hypot(*(lab.center_uv - [candidate.u, candidate.v]))).instance

    def close(self) -> None:
        self.scene.close()


JITTER_FRAMES = 5  # frames at 30 Hz (the first is the one picked from) where parts move or the sensor is noisy
JITTER_MATCH_PX = 20.0  # a later frame's candidate within this of the target's centre is its prediction
CALIBRATION_SHIFT_M = 0.0015  # a failed grasp moved this far by the camera estimate is a CALIBRATION failure

_worker: TrialRunner | None = None
_video_dir: Path | None = None
_video_count = 0


def _video_path(video_dir: Path | None, count: int, index: int) -> Path | None:
    return video_dir / f"trial_{index:04d}.mp4" if video_dir is not None and index < count else None


def _init_worker(spec: TrialSpec, video_dir: Path | None = None, video_count: int = 0) -> None:
    global _worker, _video_dir, _video_count
    _video_dir, _video_count = video_dir, video_count
    # One thread per worker process: workers already fill the cores, and oversubscribed
    # OpenMP threads (torch) or llvmpipe threads slow everything down many times over.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("LP_NUM_THREADS", "1")
    _worker = TrialRunner(spec)


def _run_in_worker(index: int) -> dict:
    return _worker.run(index, _video_path(_video_dir, _video_count, index))


def prepare_run_dir(out: Path, spec: TrialSpec, resume: bool) -> set[int]:
    """Create or check the run folder; returns the trial indices already done."""
    results.claim_run_folder(out, spec.to_dict(), resume, "trial run")
    return {r["trial"] for r in results.read_rows(out / "attempts.jsonl")}


def run_trials(spec: TrialSpec, trials: int, out: Path, workers: int = 1, resume: bool = False,
               progress: bool = True, video: int = 0) -> dict:
    """Run trials 0..trials-1 (skipping those already in `out`), then write the summary.
    video: record the first `video` trials as MP4 under out/videos/."""
    video_dir = out / "videos" if video > 0 else None
    done = prepare_run_dir(out, spec, resume)
    todo = [i for i in range(trials) if i not in done]
    rows_path = out / "attempts.jsonl"
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=trials, initial=trials - len(todo), desc=f"{spec.scene} / {spec.proposer}", unit="trial")
    try:
        if workers <= 1:
            runner = TrialRunner(spec)
            try:
                for i in todo:
                    results.append_row(rows_path, runner.run(i, _video_path(video_dir, video, i)))
                    if bar:
                        bar.update(1)
            finally:
                runner.close()
        elif todo:
            ctx = mp.get_context("spawn")
            with ctx.Pool(workers, initializer=_init_worker, initargs=(spec, video_dir, video)) as pool:
                for row in pool.imap_unordered(_run_in_worker, todo):
                    results.append_row(rows_path, row)
                    if bar:
                        bar.update(1)
    finally:
        if bar:
            bar.close()
    return write_summary(out, spec, trials)


def write_summary(out: Path, spec: TrialSpec, trials: int) -> dict:
    rows = sorted((r for r in results.read_rows(out / "attempts.jsonl") if r["trial"] < trials),
                  key=lambda r: r["trial"])
    summary = summarize(rows)
    summary.update(scene=spec.scene, proposer=spec.proposer, seed=spec.seed,
                   **describe(make_proposer(spec.proposer, **spec.proposer_args)))
    results.write_json_atomic(out / "summary.json", summary)
    table = format_table(summary, f"{spec.scene} / {spec.proposer} (seed {spec.seed})")
    results.write_text_atomic(out / "summary.md", table)
    summary["table"] = table
    return summary
