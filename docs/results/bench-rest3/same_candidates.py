"""The grasp stage compiled gives the same candidates: every listed proposer's propose() on the first 4 frames of
each scene, on the commit before (experiments/before_after.py says how to set up its worktree) and on this tree,
each in its own process (one torch thread), compared field for field.

    python docs/results/bench-rest3/same_candidates.py > docs/results/bench-rest3/same_candidates.txt"""

import dataclasses
import os
import pickle
import subprocess
import sys
import tempfile

RUNS = [("bin-v0", ["classical", "yolov8-n", "soe-yolov8-n"]),
        ("bin-dense-v0", ["classical", "yolov8-n", "yolov8-p2-n", "soe-yolov8-n"]),
        ("conveyor-v0", ["yolov8-n", "soe-yolov8-n"]), ("fixture-v0", ["yolov8-n", "soe-yolov8-n", "classical"]),
        ("heap-v0", ["classical", "soe-yolov8-n"]), ("bits-v0", ["csam-yolo"]), ("household-v0", ["classical"])]
FRAMES = 4


def dump(path: str) -> None:
    import numpy as np
    import torch

    from binpick.detector.proposer import make_proposer
    from binpick.experiments.proposer_bench import _frames

    torch.set_grad_enabled(False)
    torch.set_num_threads(1)
    out = {}
    for scene, names in RUNS:
        frames = _frames(scene, FRAMES)
        for name in names:
            for options in ({}, {"terminals": "sleeve"}) if name in ("yolov8-n", "soe-yolov8-n") else ({},):
                proposer = make_proposer(name, **options)
                out[(scene, name, str(options))] = [
                    [{k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in dataclasses.asdict(c).items()}
                     for c in proposer.propose(frame)] for frame in frames]
    with open(path, "wb") as f:
        pickle.dump(out, f)


def main() -> None:
    from binpick.experiments.before_after import environment

    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        for which in ("before", "after"):
            path = os.path.join(tmp, which)
            subprocess.run([sys.executable, __file__, "--dump", path], env=environment(which == "before"), check=True)
            with open(path, "rb") as f:
                results[which] = pickle.load(f)
    before, after = results["before"], results["after"]
    assert before.keys() == after.keys()
    total = same = 0
    for key in before:
        for frame_before, frame_after in zip(before[key], after[key], strict=True):
            total += max(len(frame_before), len(frame_after))
            same += sum(a == b for a, b in zip(frame_before, frame_after, strict=False))
    print(f"{len(before)} proposer/scene runs, {FRAMES} frames each: {same} of {total} candidates identical "
          "field for field (floats bit for bit)")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--dump"]:
        dump(sys.argv[2])
    else:
        main()
