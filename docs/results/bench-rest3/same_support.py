"""The compiled support fit and height map against the commit before's numpy ones (its classical/support.py,
loaded from the worktree that experiments/before_after.py sets up): 3 frames of seven scenes, two seeds each,
planes and height maps compared bit for bit, then both timed, alternating.

    python docs/results/bench-rest3/same_support.py > docs/results/bench-rest3/same_support.txt"""

import time

import numpy as np

from binpick.detector.classical import support
from binpick.experiments.before_after import before_module
from binpick.experiments.proposer_bench import _frames

SCENES = ["bin-v0", "bin-dense-v0", "conveyor-v0", "fixture-v0", "heap-v0", "bits-v0", "household-v0"]


def main() -> None:
    before = before_module("detector/classical/support.py")
    frames = [frame for scene in SCENES for frame in _frames(scene, 3)]
    planes = maps = total = 0
    for frame in frames:
        for seed in (0, 1):
            plane_before = before.fit_support_plane(frame, seed=seed)
            plane_after = support.fit_support_plane(frame, seed=seed)
            planes += bool(np.array_equal(plane_before[0], plane_after[0]) and plane_before[1] == plane_after[1])
            map_before = before.height_map(frame, plane_before)
            maps += bool(np.array_equal(map_before, support.height_map(frame, plane_before), equal_nan=True)
                         and np.array_equal(np.nan_to_num(map_before, nan=0.0),
                                            support.height_map(frame, plane_before, missing=0.0)))
            total += 1
    print(f"{len(frames)} frames x 2 seeds: planes bit for bit {planes} of {total}, height maps {maps} of {total}")
    for module in (support, before, support, before, support):  # the first call of the compiled one: its load
        t = time.perf_counter()
        for frame in frames:
            module.height_map(frame, module.fit_support_plane(frame))
        ms = 1000 * (time.perf_counter() - t) / len(frames)
        print(f"{'after' if module is support else 'before'}: fit + height map {ms:.2f} ms a frame")


if __name__ == "__main__":
    main()
