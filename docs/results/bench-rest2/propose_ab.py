"""Whole propose() beside its network (experiments/proposer_bench.py), the commit before and this tree,
alternating, each in its own process:

    git worktree add /tmp/before COMMIT_BEFORE
    mkdir -p /tmp/bp_before && ln -sfn /tmp/before /tmp/bp_before/binpick   # `import binpick` finds the old tree
    python docs/results/bench-rest2/propose_ab.py OUT_DIR [ROUNDS]

writes OUT_DIR/propose.json (every run's rows) and propose.md (the table)."""

import json
import os
import subprocess
import sys
from pathlib import Path

SHIPPED = (("yolov8-n", "bin-dense-v0"), ("yolov8-p2-n", "bin-dense-v0"), ("soe-yolov8-n", "bin-dense-v0"),
           ("csam-yolo", "bits-v0"))
CODE = ("import json; from binpick.experiments.proposer_bench import bench_proposers; "
        f"print(json.dumps(bench_proposers(shipped={SHIPPED!r})))")


def measure(which: str) -> list[dict]:
    env = dict(os.environ, MUJOCO_GL="egl")
    if which == "before":
        env["PYTHONPATH"] = "/tmp/bp_before"
    text = subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(text.strip().splitlines()[-1])


def table(runs: dict, rounds: int) -> str:
    def cells(which: str, i: int, value) -> str:
        return " / ".join(value(runs[f"{which}{r}"][i]) for r in range(1, rounds + 1))

    lines = ["| proposer | frames of | network ms, before | propose() ms, before | network ms, after | "
             "propose() ms, after | propose() - network, before ; after | propose() / network, before ; after |",
             "|" + "---|" * 8]
    for i, row in enumerate(runs["before1"]):
        net, whole = (lambda x: f"{x['network_ms']:.0f}"), (lambda x: f"{x['propose_ms']:.0f}")
        rest, ratio = (lambda x: f"{x['propose_ms'] - x['network_ms']:.0f}"), (lambda x: f"{x['ratio']:.2f}")
        lines.append(f"| {row['proposer']} | {row['scene']} | {cells('before', i, net)} | {cells('before', i, whole)} "
                     f"| {cells('after', i, net)} | {cells('after', i, whole)} | {cells('before', i, rest)} ; "
                     f"{cells('after', i, rest)} | {cells('before', i, ratio)} ; {cells('after', i, ratio)} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    out, rounds = Path(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 2
    out.mkdir(parents=True, exist_ok=True)
    runs = {}
    for r in range(1, rounds + 1):
        for which in ("before", "after"):
            runs[f"{which}{r}"] = measure(which)
            print(which, r, [(x["proposer"], round(x["network_ms"]), round(x["propose_ms"]))
                             for x in runs[f"{which}{r}"]], flush=True)
    (out / "propose.json").write_text(json.dumps(runs, indent=1))
    (out / "propose.md").write_text(table(runs, rounds))
    print(table(runs, rounds))


if __name__ == "__main__":
    main()
