"""How often mask_grasp's centre depth (the median depth over the part's mask, its dropout holes filled) counts
the filled holes' missing depth, which reads 0, and how far that moves the centre depth against the median of
the pixels with depth: the box proposers' masks on the first 5 frames of five scenes (a finding for a later
issue; nothing in binpick uses this script).

    python docs/results/centre-depth/zeros_in_median.py > docs/results/centre-depth/zeros_in_median.txt"""

import numpy as np
import torch

from binpick.detector import classical_proposer
from binpick.detector.proposer import make_proposer
from binpick.experiments.proposer_bench import _frames

SCENES = [("bin-v0", "yolov8-n"), ("bin-dense-v0", "yolov8-n"), ("conveyor-v0", "yolov8-n"),
          ("fixture-v0", "yolov8-n"), ("bits-v0", "csam-yolo")]


def main() -> None:
    torch.set_grad_enabled(False)
    masks = []  # (pixels without depth, pixels, median of all, median of those with depth)
    filled_window = classical_proposer.filled_window

    def record(mask, depth, within=None):
        sub, window = filled_window(mask, depth, within)
        d = depth[window][sub]
        masks.append((int((d == 0).sum()), d.size, float(np.median(d)), float(np.median(d[d > 0]))))
        return sub, window

    classical_proposer.filled_window = record
    for scene, name in SCENES:
        proposer, first = make_proposer(name), len(masks)
        for frame in _frames(scene, 5):
            proposer.propose(frame)
        hit = [m for m in masks[first:] if m[0]]
        moved = [1000 * (m[3] - m[2]) for m in hit]
        print(f"{scene} ({name}): {len(masks) - first} masks, {len(hit)} hold filled pixels without depth "
              f"(a mean {np.mean([m[0] / m[1] for m in hit]):.3f} of their pixels); the centre depth moves "
              f"{min(moved):.2f} to {max(moved):.2f} mm, more than 1 mm in {sum(x > 1 for x in moved)}")


if __name__ == "__main__":
    main()
