"""A trial's wall time beside its physics and render time, and the harness overhead over physics + render, per
scene (`binpick bench`'s scene figures: experiments/bench.py, 5 oracle trials a scene), the commit before and
this tree, alternating, each in its own process (experiments/before_after.py says how to set up the commit
before):

    python docs/results/bench-harness/harness_ab.py OUT_DIR [ROUNDS]

writes OUT_DIR/harness.json (every run's figures) and harness.md (the table)."""

import sys

from binpick.experiments import before_after

TRIALS = 5
CODE = ("import json; from binpick.experiments.bench import bench_scenes; "
        f"print(json.dumps(bench_scenes({TRIALS})))")


def table(runs: dict, rounds: int) -> str:
    scenes = [k.split(".")[0] for k in runs["before1"] if k.endswith(".seconds_per_trial")]

    def cells(scene: str, key: str, digits: int) -> str:
        return " ; ".join(" / ".join(f"{runs[f'{w}{r}'][f'{scene}.{key}']:.{digits}f}" for r in range(1, rounds + 1))
                          for w in ("before", "after"))

    lines = ["| scene | s/trial, before ; after | physics s, before ; after | overhead over physics + render, %, "
             "before ; after | trials/min on 2 workers, before ; after |", "|---|---|---|---|---|"]
    lines += [f"| {s} | {cells(s, 'seconds_per_trial', 2)} | {cells(s, 'physics_s_per_trial', 2)} | "
              f"{cells(s, 'overhead_pct', 1)} | {cells(s, 'trials_per_min_2_workers', 1)} |" for s in scenes]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    before_after.main(CODE, "harness", table, lambda figures: {k.split(".")[0]: round(v, 1) for k, v in figures.items()
                                                               if k.endswith(".overhead_pct")}, sys.argv)
