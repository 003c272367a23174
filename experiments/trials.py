"""The trial harness: one seeded scene, one perception, one attempt, one result row.

A trial: reset the scene from the trial seed, settle, observe the top camera, ask the
proposer, lift its best candidate to a world grasp, execute it, and judge the outcome
against ground truth.  Rows are appended to attempts.jsonl as trials finish, so a
killed run loses at most the trials in flight and `resume` carries on.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from binpick.controllers.attempt import act, perceive
from binpick.controllers.calibration import calibrate
from binpick.controllers.executor import GraspExecutor
from binpick.controllers.ik import ArmIK
from binpick.controllers.judge import Outcome, TrialRow, intended_part
from binpick.controllers.start_pose import make_scene
from binpick.detector.proposer import (
    check_proposer,
    check_tool,
    describe,
    is_privileged,
    make_proposer,
    reset_for_trial,
)
from binpick.experiments import results
from binpick.experiments.limits import MAX_TRIALS, MAX_WORKERS
from binpick.experiments.metrics import format_table, summarize
from binpick.experiments.overlap import warn_overlap
from binpick.experiments.video import TrialVideo
from binpick.experiments.workers import LOCAL, Backend, one_thread_per_worker, parallel
from binpick.sim import files
from binpick.sim.cells import make_workcell
from binpick.sim.config import SceneConfig, scene_key
from binpick.sim.errors import SimulationInvalid
from binpick.sim.labels import grasp_centre_uv
from binpick.sim.layout import sample_layout
from binpick.sim.physics import step_physics


@dataclass(frozen=True, kw_only=True)
class TrialSpec:
    """What a run measures.  proposer_args: keyword arguments of the proposer."""

    scene: str
    scene_config: SceneConfig
    proposer: str
    proposer_args: dict = field(default_factory=dict)
    seed: int = 0

    def __post_init__(self) -> None:
        results.check_seed(self.seed)
        check_proposer(self.proposer, self.proposer_args)  # the name and options, without loading weights
        sample_layout(self.scene_config, make_workcell(self.scene_config), np.random.default_rng(0))  # they fit

    def trial_seed(self, index: int) -> int:
        """Seed of trial `index`, derived from the run seed (independent streams)."""
        return int(np.random.SeedSequence([self.seed, index]).generate_state(1)[0])

    def to_dict(self) -> dict:
        return {"scene": self.scene, "scene_config": self.scene_config.to_dict(), "proposer": self.proposer,
                "proposer_args": self.proposer_args, "seed": self.seed}


class TrialRunner:
    """Holds one scene, one IK solver and one proposer; runs trials one after another."""

    def __init__(self, spec: TrialSpec, proposer=None) -> None:
        """proposer: the one the run built already (else built here)."""
        self.spec = spec
        # The proposer first: a plugin's native libraries (a CUDA torch's triton brings its own LLVM) then load
        # before the renderer's (Mesa's llvmpipe), which they may clash with when loaded after it.
        self.proposer = proposer if proposer is not None else make_proposer(spec.proposer, **spec.proposer_args)
        self.scene = make_scene(spec.scene_config)
        self.ik = ArmIK(robot=spec.scene_config.robot)
        estimated = spec.scene_config.camera_pose == "estimated"
        self.calibration_scene = make_scene(spec.scene_config) if estimated else None  # calibrate()'s own

    def run(self, index: int, video: Path | None = None) -> dict:
        """One trial; `video`: write an MP4 of the attempt from the view camera there."""
        t0 = time.perf_counter()
        seed = self.spec.trial_seed(index)
        scene = self.scene
        row = TrialRow(trial=index, seed=seed, scene=self.spec.scene, proposer=self.spec.proposer,
                       sensor=scene.config.sensor.label)
        estimated = scene.config.camera_pose == "estimated"
        calibration = calibrate(self.calibration_scene, seed) if estimated else None
        if calibration is not None:
            row.calibration = calibration.to_dict()
        try:
            scene.reset(seed)
            row.draws = scene.draws
            reset_for_trial(self.proposer, seed)
            perception = perceive(scene, self.proposer, calibration)
            if perception.candidates and not is_privileged(self.proposer):  # the oracle's centre is the truth's
                target = intended_part(perception.candidates[0], perception.truth)
                if target is not None:
                    row.jitter_px = self._jitter(perception, calibration, target)
        except SimulationInvalid as e:  # settling, or the look-ahead of the jitter pass, blew up
            row.judged(Outcome.SIM_INVALID, str(e))
        else:
            recorder = TrialVideo(scene, video) if video is not None else None
            try:
                act(scene, GraspExecutor(scene, self.ik), perception, row, estimated, on_step=recorder)
            finally:
                if recorder is not None:
                    recorder.close()
        row.wall_s = time.perf_counter() - t0
        return row.to_dict()

    def _jitter(self, perception, calibration, target: int) -> list[float] | None:
        """Frame-to-frame jitter of the predicted centre of the target part, px (DESIGN.md): over
        JITTER_FRAMES consecutive 30 Hz frames, |change of the prediction - true motion|.  Only where
        parts move (a running belt) or the sensor is noisy; the simulation and the sensor's random state
        are restored afterwards, so the attempt is the one it would have been."""
        scene = self.scene
        moving = bool(np.linalg.norm(scene.cell.surface_velocity()) > 0)
        if not (moving or scene.config.sensor.active):
            return None
        m, d = scene.model, scene.data
        snapshot = scene.snapshot()
        best = perception.candidates[0]
        predicted = [np.array([best.u, best.v])]
        true = [next(lab for lab in perception.truth.labels if lab.instance == target).center_uv]
        steps = max(1, int(round(1.0 / 30.0 / m.opt.timestep)))
        try:
            for _ in range(JITTER_FRAMES - 1):
                step_physics(m, d, steps, "measuring jitter")
                later = perceive(scene, self.proposer, calibration, labels=False)  # the target's centre is enough
                centre = grasp_centre_uv(scene, scene.parts[target], later.truth.K, later.truth.T_world_camera)
                near = [np.array([c.u, c.v]) for c in later.candidates]
                near = [p for p in near if np.linalg.norm(p - centre) < JITTER_MATCH_PX]
                predicted.append(min(near, key=lambda p: np.linalg.norm(p - centre)) if near else None)
                true.append(centre)
        finally:
            scene.restore(snapshot)
        return [float(np.linalg.norm((predicted[k] - predicted[k - 1]) - (true[k] - true[k - 1])))
                for k in range(1, len(true)) if predicted[k] is not None and predicted[k - 1] is not None]

    def close(self) -> None:
        self.scene.close()
        if self.calibration_scene is not None:
            self.calibration_scene.close()


JITTER_FRAMES = 5  # frames at 30 Hz (the first is the one picked from) where parts move or the sensor is noisy
JITTER_MATCH_PX = 20.0  # a later frame's candidate within this of the target's centre is its prediction


_worker: TrialRunner | None = None
_worker_error: BaseException | None = None  # why this worker could not start (raised by its first task)
_video_dir: Path | None = None
_video_count = 0


def _video_path(video_dir: Path | None, count: int, index: int) -> Path | None:
    return video_dir / f"trial_{index:04d}.mp4" if video_dir is not None and index < count else None


def _init_worker(spec: TrialSpec, video_dir: Path | None = None, video_count: int = 0) -> None:
    """Start a worker; a failure is kept and raised by its first task (an initializer that raises makes
    the pool start workers again and again, without end)."""
    global _worker_error
    try:
        _start_worker(spec, video_dir, video_count)
    except BaseException as e:  # handed on to the parent by _run_in_worker
        _worker_error = e


def _start_worker(spec: TrialSpec, video_dir: Path | None, video_count: int) -> None:
    global _worker, _video_dir, _video_count
    _video_dir, _video_count = video_dir, video_count
    one_thread_per_worker()
    _worker = TrialRunner(spec)


def _run_in_worker(index: int) -> dict:
    if _worker_error is not None:
        raise _worker_error
    if index == _worker.spec.scene_config.fault.worker_exit:
        os._exit(3)  # fault injection (tests): this worker dies in the middle of its trial
    return _worker.run(index, _video_path(_video_dir, _video_count, index))




def run_trials(spec: TrialSpec, trials: int, out: Path, workers: int = 1, resume: bool = False,
               progress: bool = True, video: int = 0, on_row=None, backend: Backend = LOCAL) -> dict:
    """Run trials 0..trials-1 (skipping those already in `out`), then write the summary.
    video: record the first `video` trials as MP4 under out/videos/.  on_row(row): called as each row is
    written (a sweep's progress bar).  backend: where the workers run (local processes or Ray actors; a
    trial retried after its Ray worker died is recorded in out/retries.jsonl)."""
    results.check_count(trials, "--trials", 1, MAX_TRIALS)
    results.check_count(workers, "--workers", 1, MAX_WORKERS)
    results.check_count(video, "--video", 0, trials)
    backend.start(workers)
    rows = out / "attempts.jsonl"
    with files.run_lock(out), results.claimed(out, spec.to_dict(), resume, "trial run",
                                                lambda: rows.exists() and rows.stat().st_size > 0), \
            files.write_fault(spec.scene_config.fault.enospc):
        return _run_locked(spec, trials, out, workers, progress, video, on_row, backend)


def _run_locked(spec: TrialSpec, trials: int, out: Path, workers: int, progress: bool, video: int,
                on_row=None, backend: Backend = LOCAL) -> dict:
    video_dir = out / "videos" if video > 0 else None
    rows_path = out / "attempts.jsonl"
    done = {r["trial"] for r in results.trial_rows(rows_path)}
    proposer = make_proposer(spec.proposer, **spec.proposer_args)  # the run's one (workers build their own)
    check_tool(proposer, spec.proposer, spec.scene_config.tool)
    results.keep_one_proposer(out, describe(proposer), bool(done))
    warn_overlap(spec.proposer, proposer,
                 {scene_key(spec.scene, spec.scene_config): [spec.trial_seed(i) for i in range(trials)]})
    todo = [i for i in range(trials) if i not in done]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=trials, initial=trials - len(todo), desc=f"{spec.scene} / {spec.proposer}", unit="trial")

    def record(row: dict) -> None:
        files.append_row(rows_path, row)
        if bar:
            bar.update(1)
        if on_row:
            on_row(row)

    def retried(trial: int, reason: str) -> None:
        files.append_row(out / "retries.jsonl", {"trial": trial, "reason": reason, "time": time.time()})

    try:
        if workers <= 1 and backend.in_process:
            runner = TrialRunner(spec, proposer)
            try:
                for i in todo:
                    record(runner.run(i, _video_path(video_dir, video, i)))
            finally:
                runner.close()
        elif todo:
            for row in parallel(_run_in_worker, todo, workers, _init_worker, (spec, video_dir, video), "trial",
                                backend, retried):
                record(row)
    finally:
        if bar:
            bar.close()
    return write_summary(out, spec, trials, describe(proposer))


def write_summary(out: Path, spec: TrialSpec, trials: int, proposer_description: dict) -> dict:
    rows = results.run_trial_rows(out, trials)
    summary = summarize(rows)
    summary.update(scene=spec.scene, proposer=spec.proposer, seed=spec.seed, **proposer_description)
    files.write_json_atomic(out / "summary.json", summary)
    table = format_table(summary, f"{spec.scene} / {spec.proposer} (seed {spec.seed})")
    files.write_text_atomic(out / "summary.md", table)
    summary["table"] = table
    return summary
