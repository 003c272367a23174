"""datagen's labeled frames per second and a whole frame's render (`binpick bench`'s figures:
experiments/bench.py), the commit before and this tree, alternating, each in its own process
(experiments/before_after.py says how to set up the commit before):

    python docs/results/bench-datagen/datagen_ab.py OUT_DIR [ROUNDS]

writes OUT_DIR/datagen.json (every run's figures) and datagen.md (the table)."""

import sys

from binpick.experiments import before_after

CODE = ("import json; from binpick.experiments.bench import bench_datagen, bench_render; "
        "from binpick.sim.config import scene_config; from binpick.sim.scene import Scene; "
        "s = Scene(scene_config('bin-v0')); s.reset(0); r = bench_render(s, 60); s.close(); "
        "r.update(bench_datagen(60)); print(json.dumps(r))")
FIGURES = ("render_frame_fps", "datagen_steady_frames_per_s_1_workers", "datagen_steady_frames_per_s_2_workers",
           "datagen_frames_per_s_1_workers", "datagen_frames_per_s_2_workers")


def table(runs: dict, rounds: int) -> str:
    lines = ["| figure | before (each round) | after (each round) |", "|---|---|---|"]
    for name in FIGURES:
        cells = [" / ".join(f"{runs[f'{w}{r}'][name]:.1f}" for r in range(1, rounds + 1)) for w in ("before", "after")]
        lines.append(f"| {name} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    before_after.main(CODE, "datagen", table, lambda figures: {k: round(figures[k], 1) for k in FIGURES}, sys.argv)
