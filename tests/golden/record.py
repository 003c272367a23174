"""Record the golden rows (issue 16: the behaviour a refactor must keep; recorded again when a change is meant to
change rows, as issue 18's timing of an attempt did): the first 20 oracle trials of the first seven
scenes and the first 10 soe-yolov8-n trials on bin-dense-v0, run seed 0, one worker, timings left out.

    python tests/golden/record.py                          # writes tests/golden/rows.jsonl.gz
    python tests/golden/record.py bin-dense-v0/soe-yolov8-n   # records those runs again, keeps the others' rows

tests/test_golden_rows.py reruns some of them (all of them with -m slow) and compares field by field."""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

import torch
from tqdm import tqdm

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent.parent))

from binpick.controllers.judge import TrialRow  # noqa: E402
from binpick.experiments.trials import TrialRunner, TrialSpec  # noqa: E402
from binpick.sim.config import SCENES, scene_config  # noqa: E402

GOLDEN = HERE / "rows.jsonl.gz"
GOLDEN_SCENES = list(SCENES)[:7]  # the scenes of the recording (the heaps came later)
RUNS = [(scene, "oracle", 20) for scene in GOLDEN_SCENES] + [("bin-dense-v0", "soe-yolov8-n", 10)]


def golden_spec(scene: str, proposer: str) -> TrialSpec:
    return TrialSpec(scene=scene, scene_config=scene_config(scene), proposer=proposer, seed=0)


def main(only: list[str]) -> None:
    """Record every run, or only the SCENE/PROPOSER runs named (the others' recorded rows are kept)."""
    torch.set_num_threads(1)  # as in worker processes and in the test suite: oneDNN's sums depend on the threads
    names = [f"{scene}/{proposer}" for scene, proposer, _ in RUNS]
    unknown = sorted(set(only) - set(names))
    if unknown:
        sys.exit(f"no golden run {unknown[0]!r}; the runs: {', '.join(names)}")
    kept = [json.loads(line) for line in gzip.decompress(GOLDEN.read_bytes()).decode().splitlines()] if only else []
    rows = []
    for (scene, proposer, n), name in zip(RUNS, names, strict=True):
        if only and name not in only:
            rows += [r for r in kept if (r["scene"], r["proposer"]) == (scene, proposer)]
            continue
        runner = TrialRunner(golden_spec(scene, proposer))
        rows += [TrialRow.comparable(runner.run(i)) for i in tqdm(range(n), desc=f"{scene} / {proposer}")]
        runner.close()
    data = "".join(json.dumps(r, sort_keys=True) + "\n" for r in rows).encode()
    GOLDEN.write_bytes(gzip.compress(data, compresslevel=9, mtime=0))
    print(f"wrote {len(rows)} rows to {GOLDEN}")


if __name__ == "__main__":
    main(sys.argv[1:])
