"""`binpick bench`: speed of physics, rendering, IK, trials and the control loop; JSON + Markdown.

Every figure is measured on this machine when the command runs (nothing is copied in).
Units are in the key names.
"""

from __future__ import annotations

import json
import platform
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from binpick.controllers.ik import ArmIK
from binpick.controllers.start_pose import make_scene
from binpick.experiments.datagen import DatagenSpec, generate
from binpick.experiments.trials import TrialRunner, TrialSpec, run_trials
from binpick.sim import timing
from binpick.sim.config import SCENES, scene_config
from binpick.sim.files import read_json, write_json_atomic, write_text_atomic
from binpick.sim.poses import tool_down_pose
from binpick.sim.robot import HOME_QPOS
from binpick.sim.scene import TOP_CAMERA, Scene


def _timeit(fn, n: int) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n


def bench_physics(scene: Scene, steps: int = 3000) -> dict:
    m, d = scene.model, scene.data
    t = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    rate = steps / (time.perf_counter() - t)
    return {"physics_steps_per_s": rate, "physics_realtime_factor": rate * m.opt.timestep}


def bench_render(scene: Scene, n: int = 30) -> dict:
    r = scene.renderer
    return {
        "render_rgb_fps": 1.0 / _timeit(lambda: r.rgb(TOP_CAMERA), n),
        "render_depth_fps": 1.0 / _timeit(lambda: r.depth(TOP_CAMERA), n),
        "render_seg_fps": 1.0 / _timeit(lambda: r.segmentation(TOP_CAMERA), n),
        "render_frame_fps": 1.0 / _timeit(lambda: scene.observe(TOP_CAMERA), n),
    }


TRAY_PICK_CENTRE = np.array([0.45, 0.0])  # bin-v0's tray, world m


def bench_ik(n: int = 50, seed: int = 0) -> dict:
    ik = ArmIK()
    rng = np.random.default_rng(seed)
    times, converged = [], 0
    for _ in range(n):
        p = np.array([*(TRAY_PICK_CENTRE + rng.uniform(-0.12, 0.12, 2)), rng.uniform(0.01, 0.3)])
        T = tool_down_pose(p, rng.uniform(-np.pi / 2, np.pi / 2))
        t = time.perf_counter()
        res = ik.solve(T, HOME_QPOS)
        times.append(time.perf_counter() - t)
        converged += res.converged
    return {"ik_solve_ms_median": 1000 * float(np.median(times)), "ik_converged_fraction": converged / n}


def bench_control_loop(scene: Scene, seconds: float = 2.0) -> dict:
    """Control steps per second at 20 Hz: 50 ms of physics plus one RGB-D render per step."""
    m, d = scene.model, scene.data
    n_sub = int(round(0.05 / m.opt.timestep))
    r = scene.renderer
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(n_sub):
            mujoco.mj_step(m, d)
        r.rgb(TOP_CAMERA)
        r.depth(TOP_CAMERA)
        steps += 1
    return {"control_steps_per_s_20hz_rgbd": steps / (time.perf_counter() - t0)}


def bench_trials(trials: int) -> dict:
    out = {}
    spec = TrialSpec(scene="bin-v0", scene_config=scene_config("bin-v0"), proposer="oracle", seed=12345)
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            summary = run_trials(spec, trials, Path(tmp), workers=workers, progress=False)
            wall = time.perf_counter() - t
        out[f"seconds_per_trial_{workers}_workers"] = wall / trials
        out[f"success_rate_{workers}_workers"] = summary["success_rate"]
    return out


def bench_datagen(frames: int) -> dict:
    """Labeled 640x480 bin-v0 frames per second written by `binpick datagen` (one new scene per frame) on 1 and 2
    workers: over the whole command (workers started, scenes built, COCO/YOLO/Cornell exports written) and in
    the steady state (from the frame after every worker's first to the last)."""
    out = {}
    spec = DatagenSpec(scene="bin-v0", scene_config=scene_config("bin-v0"), frames=frames, seed=12345)
    for workers in (1, 2):
        stamps: list[float] = []
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            generate(spec, Path(tmp) / "data", workers=workers, progress=False,
                     on_sequence=lambda _n, stamps=stamps: stamps.append(time.perf_counter()))
            out[f"datagen_frames_per_s_{workers}_workers"] = frames / (time.perf_counter() - t)
        out[f"datagen_steady_frames_per_s_{workers}_workers"] = _steady_rate(stamps, workers)
    return out


def bench_scenes(trials: int, scene_ids=None) -> dict:
    """Per scene: the physics real-time factor on one core (settled scene, arm holding still); a trial's wall
    time on one worker beside where it went (its simulated seconds, the time in physics steps, in render
    passes and in IK, sim/timing.py) and the harness overhead over physics + rendering, %; oracle trials per
    minute on one worker and on two (two: from the third row on, when both workers are started)."""
    out = {}
    for scene_id in scene_ids or SCENES:
        config = scene_config(scene_id)
        scene = make_scene(config)
        scene.reset(0)
        out[f"{scene_id}.physics_realtime_factor"] = bench_physics(scene, steps=1000)["physics_realtime_factor"]
        scene.close()
        spec = TrialSpec(scene=scene_id, scene_config=config, proposer="oracle", seed=12345)
        runner = TrialRunner(spec)
        walls, parts, rows = [], [], []
        for i in range(trials):
            before, t = timing.snapshot(), time.perf_counter()
            rows.append(runner.run(i))
            walls.append(time.perf_counter() - t)
            parts.append(timing.since(before))
        runner.close()
        wall = float(np.mean(walls))
        physics, render = (float(np.mean([p[k] for p in parts])) for k in ("physics_s", "render_s"))
        out.update({f"{scene_id}.seconds_per_trial": wall,
                    f"{scene_id}.simulated_s_per_trial": float(np.mean([p["physics_steps"] for p in parts]))
                    * config.timestep,
                    f"{scene_id}.physics_s_per_trial": physics, f"{scene_id}.render_s_per_trial": render,
                    f"{scene_id}.renders_per_trial": float(np.mean([p["renders"] for p in parts])),
                    f"{scene_id}.ik_s_per_trial": float(np.mean([p["ik_s"] for p in parts])),
                    f"{scene_id}.overhead_pct": 100.0 * (wall - physics - render) / (physics + render),
                    f"{scene_id}.trials_per_min_1_worker": 60.0 / wall,
                    f"{scene_id}.trials_per_min_2_workers": _trials_per_minute(spec, max(trials, 4), 2),
                    f"{scene_id}.oracle_success": float(np.mean([r["success"] for r in rows]))})
    return out


def _trials_per_minute(spec: TrialSpec, trials: int, workers: int) -> float:
    """Rows per minute of a run on `workers` processes, from the row after every worker's first on."""
    stamps = []
    with tempfile.TemporaryDirectory() as tmp:
        run_trials(spec, trials, Path(tmp), workers=workers, progress=False,
                   on_row=lambda _row: stamps.append(time.perf_counter()))
    return 60.0 * _steady_rate(stamps, workers)


def _steady_rate(stamps: list[float], workers: int) -> float:
    """Items per second from the times (s) items finished, counted from the item after every worker's first."""
    return (len(stamps) - workers) / (stamps[-1] - stamps[workers - 1])


SCENE_COLUMNS = (("seconds_per_trial", "s/trial", 2), ("simulated_s_per_trial", "simulated s", 1),
                 ("physics_s_per_trial", "physics s", 2), ("render_s_per_trial", "render s", 2),
                 ("renders_per_trial", "render passes", 0), ("ik_s_per_trial", "IK s", 2),
                 ("overhead_pct", "overhead over physics + render, %", 0),
                 ("trials_per_min_1_worker", "trials/min, 1 worker", 1),
                 ("trials_per_min_2_workers", "trials/min, 2 workers", 1))


def scene_table(report: dict) -> str:
    """The per-scene figures of bench_scenes as one Markdown table."""
    scenes = [k.split(".")[0] for k in report if k.endswith(".seconds_per_trial")]
    head = ["scene", *(title for _, title, _ in SCENE_COLUMNS)]
    rows = [[s, *(f"{report[f'{s}.{key}']:.{digits}f}" for key, _, digits in SCENE_COLUMNS)] for s in scenes]
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                     + ["| " + " | ".join(r) + " |" for r in rows])


COMPARED = (("datagen_steady_frames_per_s_1_workers", "datagen frames/s once started, 1 worker", 1),
            ("datagen_steady_frames_per_s_2_workers", "datagen frames/s once started, 2 workers", 1),
            ("datagen_frames_per_s_2_workers", "datagen frames/s, whole command, 2 workers", 1),
            ("render_frame_fps", "sensor frames/s (RGB, depth, segmentation, sensor model)", 1),
            ("seconds_per_trial_1_workers", "bin-v0 s/trial, 1 worker", 2),
            ("seconds_per_trial_2_workers", "bin-v0 s/trial, 2 workers", 2))


def compare_table(before: dict, after: dict) -> str:
    """Markdown of two bench.json reports of one machine side by side: the headline figures, then per scene the
    seconds per trial, the overhead over physics + render (%) and trials per minute on two workers."""
    lines = ["| figure | before | after |", "|---|---|---|"]
    lines += [f"| {title} | {before[key]:.{digits}f} | {after[key]:.{digits}f} |" for key, title, digits in COMPARED
              if key in before and key in after]
    measured = {k.split(".")[0] for k in after if k.endswith(".seconds_per_trial") and k in before}
    scenes = [s for s in SCENES if s in measured] + sorted(measured - set(SCENES))  # bench.json sorts its keys
    lines += ["", "| scene | s/trial before / after | physics s before / after | overhead over physics + render, "
              "% before / after | trials/min on 2 workers before / after |", "|---|---|---|---|---|"]
    for s in scenes:
        cells = [f"{before[f'{s}.{key}']:.{digits}f} / {after[f'{s}.{key}']:.{digits}f}"
                 for key, digits in (("seconds_per_trial", 2), ("physics_s_per_trial", 2), ("overhead_pct", 0),
                                     ("trials_per_min_2_workers", 1))]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def compare_reports(before_dir: Path, after_dir: Path, out: Path) -> str:
    """compare_table of BEFORE_DIR/bench.json and AFTER_DIR/bench.json, written to out/compare.md."""
    before, after = (read_json(Path(d) / "bench.json", "a binpick bench report",
                               hint="; make it with `binpick bench --out DIR`") for d in (before_dir, after_dir))
    table = (f"# binpick bench: {before_dir} (before) and {after_dir} (after)\n\n" + compare_table(before, after))
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "compare.md", table)
    return table


def run_bench(out: Path, trials: int = 10, scene_trials: int = 3, datagen_frames: int = 60) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    scene = make_scene(scene_config("bin-v0"))
    scene.reset(0)
    report = {"machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                          "mujoco": mujoco.__version__, "image": f"{scene.config.width}x{scene.config.height}"}}
    report.update(bench_physics(scene))
    report.update(bench_render(scene))
    scene.reset(0)
    report.update(bench_control_loop(scene))
    scene.close()
    report.update(bench_ik())
    report.update(bench_trials(trials))
    report.update(bench_datagen(datagen_frames))
    report.update(bench_scenes(scene_trials))
    lines = ["# binpick bench", "", f"machine: {json.dumps(report['machine'])}", "", "| figure | value |", "|---|---|"]
    lines += [f"| {k} | {v:.3f} |" for k, v in report.items() if k != "machine" and "." not in k]
    lines += ["", f"## Oracle trials per scene ({scene_trials} on one worker; where their time went)", "",
              scene_table(report)]
    report["markdown"] = "\n".join(lines) + "\n"
    write_json_atomic(out / "bench.json", {k: v for k, v in report.items() if k != "markdown"})
    write_text_atomic(out / "bench.md", report["markdown"])
    return report
