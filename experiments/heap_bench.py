"""`binpick bench --heaps`: what heaps of 50 / 100 / 200 poured parts cost to simulate; JSON + Markdown.

Per heap: the wall time to build, pour and settle it, the simulated settling time, the physics real-time
factor of the settled heap with the arm holding still, and during one oracle trial (its simulated seconds
over the wall seconds of its physics steps, sim/timing.py, less the pouring and settling it repeats).  Measured when the
command runs, on one core.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import mujoco

from binpick.controllers.start_pose import make_scene
from binpick.experiments.bench import bench_physics
from binpick.experiments.trials import TrialRunner, TrialSpec
from binpick.sim import timing
from binpick.sim.config import scene_config
from binpick.sim.files import write_json_atomic, write_text_atomic

HEAPS = (("heap-mixed-v0", None, 50), ("heap-mixed-v0", None, 100), ("heap-mixed-v0", None, 200),
         ("heap-v0", "screw_M4x16", 200), ("heap-v0", "pin_4x20", 200), ("heap-v0", "washer_M8", 200))
"""(scene, one part type or None for the scene's mix, parts) of each heap measured."""

COLUMNS = (("pour_settle_wall_s", "pour + settle, wall s", 2), ("settle_sim_s", "settling, simulated s", 2),
           ("settled_realtime_factor", "real-time factor, settled", 1),
           ("pick_realtime_factor", "real-time factor, the pick", 2), ("pick_outcome", "pick outcome", None))


def _heap_config(scene_id: str, part_type: str | None, parts: int):
    config = scene_config(scene_id).replace(parts=parts)
    return config.replace(part_types=(part_type,)) if part_type else config


def bench_heap(scene_id: str, part_type: str | None, parts: int, seed: int = 0) -> dict:
    """The figures of one heap (COLUMNS' keys)."""
    config = _heap_config(scene_id, part_type, parts)
    spec = TrialSpec(scene=scene_id, scene_config=config, proposer="oracle", seed=seed)
    t = time.perf_counter()
    scene = make_scene(config)
    scene.build(spec.trial_seed(0))  # the scene of the trial below
    before = timing.snapshot()
    settle_sim = scene.settle()
    settling = timing.since(before)
    pour_wall = time.perf_counter() - t
    settled = bench_physics(scene, steps=500)["physics_realtime_factor"]
    scene.close()
    runner = TrialRunner(spec)
    before = timing.snapshot()
    row = runner.run(0)
    spent = timing.since(before)
    runner.close()
    # the trial pours and settles the same scene seed again, step for step: the pick is what is left
    steps, wall = spent["physics_steps"] - settling["physics_steps"], spent["physics_s"] - settling["physics_s"]
    return {"pour_settle_wall_s": pour_wall, "settle_sim_s": settle_sim, "settled_realtime_factor": settled,
            "pick_realtime_factor": steps * config.timestep / wall,
            "pick_outcome": row["outcome"]}


def heap_table(rows: list[dict]) -> str:
    head = ["scene", "parts", *(title for _, title, _ in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r[key]) if digits is None else f"{r[key]:.{digits}f}" for key, _, digits in COLUMNS]
        lines.append("| " + " | ".join([r["heap"], str(r["parts"]), *cells]) + " |")
    return "\n".join(lines)


def run_heap_bench(out: Path, heaps=HEAPS, seed: int = 0, progress: bool = True) -> dict:
    """Measure every heap of `heaps`; write heaps.json and heaps.md to `out`."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for scene_id, part_type, parts in tqdm(heaps, desc="heaps", disable=not progress):
        label = f"{scene_id} ({part_type})" if part_type else scene_id
        rows.append({"heap": label, "parts": parts, **bench_heap(scene_id, part_type, parts, seed)})
    report = {"machine": {"python": platform.python_version(), "mujoco": mujoco.__version__,
                          "processor": platform.processor() or platform.machine()}, "seed": seed, "heaps": rows}
    markdown = "\n".join(["# binpick bench --heaps", "", f"machine: {json.dumps(report['machine'])}, seed {seed}", "",
                          heap_table(rows)]) + "\n"
    write_json_atomic(out / "heaps.json", report)
    write_text_atomic(out / "heaps.md", markdown)
    report["markdown"] = markdown
    return report
