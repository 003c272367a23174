"""The terminals' grasp-centre error on fixture-test80 for every finished run of the s0-lambda3-seeds study (each
eval/VARIANT/seedK/fixture-test80/metrics.json), with its last five epochs' training L_grasp
(unweighted; train/VARIANT/seedK/log.csv). "-": an evaluation made before eval split the error by part type.

Run from the repository root (a study folder as its argument, default the shipped one):
    python docs/results/s0-lambda3-seeds/terminals.py > docs/results/s0-lambda3-seeds/terminals.md"""

import csv
import json
import sys
from pathlib import Path

TERMINALS = ("fork_terminal_M5", "ring_terminal_M5")


def main(study: Path) -> None:
    print(f"# {study.name}: terminals' median grasp-centre error on fixture-test80, px\n")
    print("| variant | seed | fork terminal | ring terminal | all parts, mean | AP_small | L_grasp, last 5 epochs |")
    print("|---|---|---|---|---|---|---|")
    for metrics_path in sorted(study.glob("eval/*/seed*/fixture-test80/metrics.json")):
        variant, seed = metrics_path.parts[-4], metrics_path.parts[-3]
        metrics = json.loads(metrics_path.read_text())
        by_type = metrics.get("center_error_px_by_type", {})  # evaluations before 2026-12-22 lack it
        fork, ring = (f"{by_type[t]['median']:.1f}" if t in by_type else "-" for t in TERMINALS)
        log = study / "train" / variant / seed / "log.csv"
        with log.open() as f:
            rows = list(csv.DictReader(f))
        grasp = [float(r["grasp"]) for r in rows[-5:]]
        grasp_range = f"{min(grasp):.2f}-{max(grasp):.2f}"
        cells = [variant.replace("_", " ", 1), seed[4:], fork, ring, f"{metrics['center_error_px']:.1f}",
                 f"{metrics['ap_small']:.3f}", grasp_range]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/results/s0-lambda3-seeds"))
