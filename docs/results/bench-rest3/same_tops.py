"""The compiled finger columns against the commit before's numpy ones (its footprint.py, loaded from the worktree
that experiments/before_after.py sets up), call by call: every column_tops_many call the classical and yolov8-n
proposers make on 3 frames of five scenes, plus every third of them tilted (an approach 5-30 degrees off vertical,
the jaws made orthogonal to it); then both timed on yolov8-n's dense-pile calls, alternating.

    python docs/results/bench-rest3/same_tops.py > docs/results/bench-rest3/same_tops.txt"""

import time

import numpy as np
import torch

from binpick.detector import classical_proposer, footprint
from binpick.detector.proposer import make_proposer
from binpick.experiments.before_after import before_module
from binpick.experiments.proposer_bench import _frames

RECORDED_DENSE: list[int] = []  # the number of calls recorded after each proposer, the first yolov8-n's
RUNS = [("bin-dense-v0", ["yolov8-n", "classical"]), ("bin-v0", ["classical", "yolov8-n"]),
        ("conveyor-v0", ["yolov8-n"]), ("fixture-v0", ["yolov8-n"]), ("heap-v0", ["classical"])]


def main() -> None:
    torch.set_grad_enabled(False)
    before = before_module("detector/footprint.py")
    calls = []

    def record(*args, **kwargs):
        calls.append((args, kwargs))
        return before.column_tops_many(*args, **kwargs)

    classical_proposer.column_tops_many = record  # mask_grasp's columns
    footprint_many, footprint.column_tops_many = footprint.column_tops_many, record  # palm_clearance's
    for scene, names in RUNS:
        frames = _frames(scene, 3)
        for name in names:
            proposer = make_proposer(name)
            for frame in frames:
                proposer.propose(frame)
            RECORDED_DENSE.append(len(calls))
    rng = np.random.default_rng(0)
    tilted = []
    for args, _ in calls[::3]:
        side = rng.normal(size=3)
        side[2] = 0.0
        side /= np.linalg.norm(side)
        tilt = np.radians(rng.uniform(5, 30))
        approach = np.array([0.0, 0.0, -np.cos(tilt)]) + side * np.sin(tilt)
        jaws = args[2] - (args[2] @ approach)[:, None] * approach
        jaws /= np.linalg.norm(jaws, axis=1)[:, None]
        tilted.append(((args[0], args[1], jaws, *args[3:6]), {"approach": approach}))
    worst, exact, finite, choices = 0.0, 0, 0, 0
    for args, kwargs in calls + tilted:
        want, got = before.column_tops_many(*args, **kwargs), footprint_many(*args, **kwargs)
        assert np.array_equal(np.isfinite(want), np.isfinite(got))
        seen = np.isfinite(want)
        worst = max(worst, float(np.abs(want[seen] - got[seen]).max(initial=0.0)))
        exact += int((want[seen] == got[seen]).sum())
        finite += int(seen.sum())
        choices += int(np.argmin(want.max(axis=1)) != np.argmin(got.max(axis=1)))  # mask_grasp's pick
    print(f"{len(calls)} calls and {len(tilted)} tilted: {finite} column tops seen, {exact} bit for bit, the largest "
          f"difference {worst:.2g} m; the jaw picked (the most finger clearance) differs in {choices}")
    dense = calls[:RECORDED_DENSE[0]]  # yolov8-n's calls on bin-dense-v0
    for name, many in [("before", before.column_tops_many), ("after", footprint_many)] * 2:
        t = time.perf_counter()
        for args, kwargs in dense:
            many(*args, **kwargs)
        print(f"{name}: {1e6 * (time.perf_counter() - t) / len(dense):.0f} us a call over yolov8-n's {len(dense)} "
              "calls on bin-dense-v0")


if __name__ == "__main__":
    main()
