"""Clutter-removal rounds on a heap (VGN / GIGA's protocol): attempt after attempt on the same heap.

A round pours the heap of its seed, then renders, proposes, executes and judges one attempt after another
(controllers.attempt, the path of a trial) without resetting the scene, until the carrier is empty, two
attempts in a row failed, or `max_attempts` were made.  Between attempts the arm goes home and the heap
settles.  Per round: grasp success rate GSR (successes / attempts), declutter rate DR (parts picked /
parts poured), first-attempt success, and picks per hour of simulated time (successes over the simulated
seconds of the executed motions, at the executor's speeds, perception not counted).  Each round is one line
of rounds.jsonl holding its attempts' rows, written when it ends, so a killed run resumes round by round.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from binpick.controllers.attempt import act, perceive
from binpick.controllers.executor import GraspExecutor
from binpick.controllers.ik import ArmIK
from binpick.controllers.judge import Outcome, TrialRow
from binpick.controllers.start_pose import make_scene
from binpick.detector.proposer import check_proposer, check_tool, describe, make_proposer, reset_for_trial
from binpick.experiments import results
from binpick.experiments.limits import MAX_WORKERS
from binpick.experiments.metrics import wilson_interval
from binpick.experiments.video import TrialVideo
from binpick.experiments.workers import LOCAL, Backend, one_thread_per_worker, parallel
from binpick.sim import files
from binpick.sim.config import SceneConfig
from binpick.sim.errors import ConfigError, SimulationInvalid

MAX_ROUNDS = 10_000
MAX_ROUND_ATTEMPTS = 1_000
FAILURES_TO_STOP = 2  # a round ends after this many failed attempts in a row (VGN's rule)


@dataclass(frozen=True, kw_only=True)
class RoundSpec:
    """What a rounds run measures.  max_attempts: the cap of attempts per round (None: the parts poured and
    10 more, as a round that empties the heap with a few failures needs)."""

    scene: str
    scene_config: SceneConfig
    proposer: str
    proposer_args: dict = field(default_factory=dict)
    seed: int = 0
    max_attempts: int | None = None

    def __post_init__(self) -> None:
        if self.scene_config.workcell != "heap":
            raise ConfigError(f"rounds empty a heap: scene {self.scene!r} is a {self.scene_config.workcell} cell; use "
                              "heap-v0 or heap-mixed-v0 (or a scene file based on them)")
        results.check_seed(self.seed)
        if self.max_attempts is not None:
            results.check_count(self.max_attempts, "--max-attempts", 1, MAX_ROUND_ATTEMPTS)
        check_proposer(self.proposer, self.proposer_args)

    @property
    def attempt_cap(self) -> int:
        return self.max_attempts if self.max_attempts is not None else self.scene_config.parts + 10

    def round_seed(self, index: int) -> int:
        """Scene seed of round `index`, derived from the run seed (the same streams as trial seeds)."""
        return int(np.random.SeedSequence([self.seed, index]).generate_state(1)[0])

    def to_dict(self) -> dict:
        return {"scene": self.scene, "scene_config": self.scene_config.to_dict(), "proposer": self.proposer,
                "proposer_args": self.proposer_args, "seed": self.seed, "max_attempts": self.attempt_cap}


def parts_in_carrier(scene) -> int:
    """Parts still in the carrier (the cell's pick area), of all poured."""
    return int(sum(bool(scene.in_pick_area(p)) for p in scene.parts))


class RoundRunner:
    """Holds one scene, one IK solver and one proposer; runs rounds one after another."""

    def __init__(self, spec: RoundSpec, proposer=None) -> None:
        """proposer: the one the run built already (else built here)."""
        self.spec = spec
        self.proposer = proposer if proposer is not None else make_proposer(spec.proposer, **spec.proposer_args)
        self.scene = make_scene(spec.scene_config)
        self.ik = ArmIK(robot=spec.scene_config.robot)

    def run(self, index: int, video: Path | None = None) -> dict:
        """One round: its figures and every attempt's row ("attempts")."""
        t0 = time.perf_counter()
        spec, scene, seed = self.spec, self.scene, self.spec.round_seed(index)
        record = {"round": index, "seed": seed, "scene": spec.scene, "proposer": spec.proposer, "attempts": []}
        try:
            scene.reset(seed)
        except SimulationInvalid as e:
            return _figures(record, initial=0, remaining=0, motion_s=0.0, stop=f"SIM_INVALID: {e}", t0=t0)
        reset_for_trial(self.proposer, seed)
        initial = remaining = parts_in_carrier(scene)
        executor = GraspExecutor(scene, self.ik)
        recorder = TrialVideo(scene, video) if video is not None else None
        failures, motion_s, stop = 0, 0.0, None
        try:
            while stop is None:
                attempt = len(record["attempts"])
                row = TrialRow(trial=attempt, seed=seed, scene=spec.scene, proposer=spec.proposer,
                               sensor=scene.config.sensor.label)
                started, t_attempt = scene.data.time, time.perf_counter()
                try:
                    act(scene, executor, perceive(scene, self.proposer), row, on_step=recorder)
                    executor.go_home()
                except SimulationInvalid as e:
                    row.judged(Outcome.SIM_INVALID, str(e))
                motion_s += scene.data.time - started
                if row.outcome != Outcome.SIM_INVALID.value:
                    try:
                        scene.settle()
                    except SimulationInvalid as e:
                        row.judged(Outcome.SIM_INVALID, f"after the attempt: {e}")
                remaining = parts_in_carrier(scene)
                row.wall_s = time.perf_counter() - t_attempt
                record["attempts"].append({**row.to_dict(), "round": index, "remaining": remaining})
                failures = 0 if row.success else failures + 1
                stop = _stop(row.outcome, remaining, failures, len(record["attempts"]), spec.attempt_cap)
        finally:
            if recorder is not None:
                recorder.close()
        return _figures(record, initial=initial, remaining=remaining, motion_s=motion_s, stop=stop, t0=t0)

    def close(self) -> None:
        self.scene.close()


def _stop(outcome: str, remaining: int, failures: int, attempts: int, cap: int) -> str | None:
    """Why a round ends after this attempt (None: it goes on)."""
    if outcome == Outcome.SIM_INVALID.value:
        return "SIM_INVALID"
    if remaining == 0:
        return "carrier empty"
    if failures >= FAILURES_TO_STOP:
        return f"{FAILURES_TO_STOP} failures in a row"
    return "attempt cap" if attempts >= cap else None


def _figures(record: dict, initial: int, remaining: int, motion_s: float, stop: str, t0: float) -> dict:
    attempts = record["attempts"]
    successes = sum(a["success"] for a in attempts)
    record.update(initial_parts=initial, remaining_parts=remaining, n_attempts=len(attempts), successes=successes,
                  gsr=successes / len(attempts) if attempts else None,
                  dr=successes / initial if initial else None,
                  first_success=bool(attempts and attempts[0]["success"]),
                  motion_s=round(motion_s, 4), picks_per_hour=3600.0 * successes / motion_s if motion_s else None,
                  stop=stop, wall_s=time.perf_counter() - t0)
    return record


_worker: RoundRunner | None = None
_worker_error: BaseException | None = None
_video_dir: Path | None = None


def _init_worker(spec: RoundSpec, video_dir: Path | None) -> None:
    global _worker, _worker_error, _video_dir
    try:
        one_thread_per_worker()
        _video_dir = video_dir
        _worker = RoundRunner(spec)
    except BaseException as e:  # handed on by the first task (an initializer that raises restarts forever)
        _worker_error = e


def _video_of(video_dir: Path | None, index: int) -> Path | None:
    return video_dir / f"round_{index:04d}.mp4" if video_dir is not None and index == 0 else None


def _run_in_worker(index: int) -> dict:
    if _worker_error is not None:
        raise _worker_error
    return _worker.run(index, _video_of(_video_dir, index))


def read_rounds(out: Path) -> list[dict]:
    """The finished rounds of a run folder (rounds.jsonl, or rounds.jsonl.gz as shipped under docs/results/),
    one per index (the first where a resume wrote one twice)."""
    packed = out / "rounds.jsonl.gz"
    if packed.is_file() and not (out / "rounds.jsonl").exists():
        rows = results.packed_rows(packed)
    else:
        rows = files.read_rows(out / "rounds.jsonl")
    seen, rounds = set(), []
    for r in rows:
        if r["round"] not in seen:
            seen.add(r["round"])
            rounds.append(r)
    return sorted(rounds, key=lambda r: r["round"])


def run_rounds(spec: RoundSpec, rounds: int, out: Path, workers: int = 1, resume: bool = False,
               progress: bool = True, video: bool = False, backend: Backend = LOCAL) -> dict:
    """Run rounds 0..rounds-1 (skipping those finished in `out`), then write the summary and the plot.
    video: record round 0 as MP4 (videos/round_0000.mp4)."""
    results.check_count(rounds, "--rounds", 1, MAX_ROUNDS)
    results.check_count(workers, "--workers", 1, MAX_WORKERS)
    backend.start(workers)
    path = out / "rounds.jsonl"
    with files.run_lock(out), results.claimed(out, spec.to_dict(), resume, "rounds run",
                                                lambda: path.exists() and path.stat().st_size > 0), \
            files.write_fault(spec.scene_config.fault.enospc):
        proposer = make_proposer(spec.proposer, **spec.proposer_args)
        check_tool(proposer, spec.proposer, spec.scene_config.tool)
        done = {r["round"] for r in read_rounds(out)}
        results.keep_one_proposer(out, describe(proposer), bool(done))
        todo = [i for i in range(rounds) if i not in done]
        video_dir = out / "videos" if video else None
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=rounds, initial=rounds - len(todo), desc=f"{spec.scene} / {spec.proposer} rounds",
                       unit="round")
        try:
            if workers <= 1 and backend.in_process:
                runner = RoundRunner(spec, proposer)
                try:
                    for i in todo:
                        files.append_row(path, runner.run(i, _video_of(video_dir, i)))
                        if bar:
                            bar.update(1)
                finally:
                    runner.close()
            elif todo:
                for record in parallel(_run_in_worker, todo, workers, _init_worker, (spec, video_dir), "round",
                                       backend):
                    files.append_row(path, record)
                    if bar:
                        bar.update(1)
        finally:
            if bar:
                bar.close()
        return write_rounds_summary(out, spec, rounds, describe(proposer))


def summarize_rounds(records: list[dict]) -> dict:
    """GSR (pooled over attempts, Wilson 95%), DR and picks per hour (mean over rounds, bootstrap 95% over
    rounds), first-attempt success (Wilson 95% over rounds)."""
    attempts = [a for r in records for a in r["attempts"]]
    successes = sum(a["success"] for a in attempts)
    firsts = sum(r["first_success"] for r in records)
    out = {"rounds": len(records), "attempts": len(attempts), "successes": successes,
           "gsr": successes / len(attempts) if attempts else None,
           "gsr_ci": list(wilson_interval(successes, len(attempts))) if attempts else None,
           "first_attempt_success": firsts / len(records) if records else None,
           "first_attempt_ci": list(wilson_interval(firsts, len(records))) if records else None,
           "stops": {s: sum(r["stop"] == s for r in records) for s in sorted({r["stop"] for r in records})},
           "failures": {}}
    for a in attempts:
        if not a["success"]:
            out["failures"][a["outcome"]] = out["failures"].get(a["outcome"], 0) + 1
    for key in ("dr", "picks_per_hour"):
        values = np.array([r[key] for r in records if r[key] is not None], dtype=float)
        out[key] = float(values.mean()) if values.size else None
        out[f"{key}_ci"] = _bootstrap_mean(values) if values.size > 1 else None
    return out


def _bootstrap_mean(values: np.ndarray, draws: int = 2000, seed: int = 0) -> list[float]:
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(draws, values.size)).mean(axis=1)
    return [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))]


def percent(value, ci) -> str:
    if value is None:
        return "-"
    return f"{100 * value:.1f}%" + (f" ({100 * ci[0]:.1f}-{100 * ci[1]:.1f}%)" if ci else "")


def rounds_table(summary: dict, title: str) -> str:
    pph = summary["picks_per_hour"]
    ci = summary["picks_per_hour_ci"]
    rows = [("rounds / attempts", f"{summary['rounds']} / {summary['attempts']}"),
            ("grasp success rate GSR (95% CI)", percent(summary["gsr"], summary["gsr_ci"])),
            ("declutter rate DR (95% CI over rounds)", percent(summary["dr"], summary["dr_ci"])),
            ("first-attempt success (95% CI)", percent(summary["first_attempt_success"], summary["first_attempt_ci"])),
            ("picks per hour, simulated motion (95% CI)",
             "-" if pph is None else f"{pph:.0f}" + (f" ({ci[0]:.0f}-{ci[1]:.0f})" if ci else "")),
            ("rounds ended by", ", ".join(f"{k} {v}" for k, v in summary["stops"].items()) or "-"),
            ("failures", ", ".join(f"{k} {v}" for k, v in sorted(summary["failures"].items())) or "none")]
    return "\n".join([f"# {title}", "", "| figure | value |", "|---|---|", *(f"| {k} | {v} |" for k, v in rows)]) + "\n"


def plot_remaining(records: list[dict], path: Path, title: str) -> None:
    """Parts left in the carrier against attempts, one line per round (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    for r in records:
        left = [r["initial_parts"], *(a["remaining"] for a in r["attempts"])]
        ax.plot(range(len(left)), left, lw=1.2, alpha=0.8, label=f"round {r['round']}" if len(records) <= 8 else None)
    ax.set_xlabel("attempt")
    ax.set_ylabel("parts left in the carrier")
    ax.set_title(title)
    ax.set_ylim(bottom=0)
    if len(records) <= 8:
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    tmp = path.with_suffix(".part.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(path)


def write_rounds_summary(out: Path, spec: RoundSpec, rounds: int, proposer_description: dict) -> dict:
    records = [r for r in read_rounds(out) if r["round"] < rounds]
    summary = summarize_rounds(records)
    summary.update(scene=spec.scene, proposer=spec.proposer, seed=spec.seed, parts=spec.scene_config.parts,
                   **proposer_description)
    title = f"{spec.scene} / {spec.proposer}: clutter removal, {spec.scene_config.parts} parts (seed {spec.seed})"
    files.write_json_atomic(out / "summary.json", summary)
    table = rounds_table(summary, title)
    files.write_text_atomic(out / "summary.md", table)
    files.write_text_atomic(out / "attempts.jsonl", "".join(json.dumps(a) + "\n" for r in records
                                                            for a in r["attempts"]))
    plot_remaining(records, out / "remaining.png", title)
    summary["table"] = table
    return summary
