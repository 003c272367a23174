"""Record the golden frames (the datagen behaviour a speed-up must keep): a few frames of `binpick datagen` from
scenes that cover the label and sensor paths (a settled tray, a soft bag, lens distortion with motion blur, a
heap with occluders), each frame as a summary of its RGB, depth and mask images and its JSON record, compared by
the rules of compare.py (floats within rounding: other CPUs round differently).

    python tests/golden/record_frames.py        # writes tests/golden/frames.json

tests/test_dataset.py makes them again and compares."""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent.parent))
sys.path.insert(0, str(HERE.parent))  # tests/, for golden.compare

from golden.compare import image_summary  # noqa: E402

from binpick.detector import dataset  # noqa: E402
from binpick.experiments.datagen import DatagenSpec, generate  # noqa: E402
from binpick.sim.config import scene_config  # noqa: E402
from binpick.sim.overrides import apply_overrides  # noqa: E402

GOLDEN_FRAMES = HERE / "frames.json"
DATASETS = [("bin-v0", 2, {}), ("bags-v0", 1, {}),
            ("household-v0", 1, {"sensor.distortion_k1": "0.05", "sensor.blur_px": "3"}),
            ("heap-mixed-v0", 1, {"occlusion": "0.3"})]  # (scene, frames, --set options)


def frame_summaries(scene: str, frames: int, options: dict[str, str]) -> dict[str, dict]:
    """Per frame id: the summary of its images (compare.image_summary, with their shapes) and its record."""
    spec = DatagenSpec(scene=scene, scene_config=apply_overrides(scene_config(scene), options), frames=frames, seed=5)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "data"
        generate(spec, root, progress=False)
        out = {}
        for fid in sorted(p.stem for p in (root / "frames").glob("*.json")):
            images = [dataset.read_image(root, kind, fid) for kind in ("rgb", "depth", "masks")]
            out[fid] = {"shapes": [f"{im.shape} {im.dtype}" for im in images], "images": image_summary(*images),
                        "record": dataset.read_record(root, fid)}
        return out


def main() -> None:
    golden = {scene: frame_summaries(scene, frames, options) for scene, frames, options in DATASETS}
    GOLDEN_FRAMES.write_text(json.dumps(golden, sort_keys=True) + "\n")
    print(f"wrote {sum(len(v) for v in golden.values())} frames to {GOLDEN_FRAMES}")


if __name__ == "__main__":
    main()
