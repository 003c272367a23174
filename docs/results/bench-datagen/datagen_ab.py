"""datagen's labeled frames per second and a whole frame's render (`binpick bench`'s figures:
experiments/bench.py), the commit before and this tree, alternating, each in its own process:

    git worktree add /tmp/before COMMIT_BEFORE
    mkdir -p /tmp/bp_before && ln -sfn /tmp/before /tmp/bp_before/binpick   # `import binpick` finds the old tree
    python docs/results/bench-datagen/datagen_ab.py OUT_DIR [ROUNDS]

writes OUT_DIR/datagen.json (every run's figures) and datagen.md (the table)."""

import json
import os
import subprocess
import sys
from pathlib import Path

CODE = ("import json; from binpick.experiments.bench import bench_datagen, bench_render; "
        "from binpick.sim.config import scene_config; from binpick.sim.scene import Scene; "
        "s = Scene(scene_config('bin-v0')); s.reset(0); r = bench_render(s, 60); s.close(); "
        "r.update(bench_datagen(60)); print(json.dumps(r))")
FIGURES = ("render_frame_fps", "datagen_steady_frames_per_s_1_workers", "datagen_steady_frames_per_s_2_workers",
           "datagen_frames_per_s_1_workers", "datagen_frames_per_s_2_workers")


def measure(which: str) -> dict:
    env = dict(os.environ, MUJOCO_GL="egl")
    if which == "before":
        env["PYTHONPATH"] = "/tmp/bp_before"
    text = subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(text.strip().splitlines()[-1])


def table(runs: dict, rounds: int) -> str:
    lines = ["| figure | before (each round) | after (each round) |", "|---|---|---|"]
    for name in FIGURES:
        cells = [" / ".join(f"{runs[f'{w}{r}'][name]:.1f}" for r in range(1, rounds + 1)) for w in ("before", "after")]
        lines.append(f"| {name} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    out, rounds = Path(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 2
    out.mkdir(parents=True, exist_ok=True)
    runs = {}
    for r in range(1, rounds + 1):
        for which in ("before", "after"):
            runs[f"{which}{r}"] = measure(which)
            print(which, r, {k: round(runs[f"{which}{r}"][k], 1) for k in FIGURES}, flush=True)
    (out / "datagen.json").write_text(json.dumps(runs, indent=1))
    (out / "datagen.md").write_text(table(runs, rounds))
    print(table(runs, rounds))


if __name__ == "__main__":
    main()
