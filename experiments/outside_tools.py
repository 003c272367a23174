"""Check a binpick dataset with outside tools, as their users would load it.

    python -m binpick.experiments.outside_tools DATASET

pycocotools loads every coco/SPLIT.json and decodes its masks; Ultralytics' own dataset
check (`check_det_dataset`) reads yolo/data.yaml.  Neither is a dependency of binpick:
install them in the environment that runs this script (Ultralytics needs a torchvision
that matches its torch).
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
from pathlib import Path

from binpick.sim.files import read_json


def check_pycocotools(root: Path) -> dict:
    from pycocotools import mask as mask_utils
    from pycocotools.coco import COCO

    out = {}
    for path in sorted((root / "coco").glob("*.json")):
        with contextlib.redirect_stdout(io.StringIO()):
            coco = COCO(str(path))
        anns = coco.loadAnns(coco.getAnnIds())
        areas_match = all(int(mask_utils.area(coco.annToRLE(a))) == a["area"] for a in anns)
        out[path.stem] = {"images": len(coco.getImgIds()), "annotations": len(anns), "mask_areas_match": areas_match}
    return out


def check_ultralytics(root: Path) -> dict:
    """Ultralytics' dataset check, then its own dataset class reads every label (it writes a
    labels/SPLIT.cache beside them, as it always does)."""
    from ultralytics.data.dataset import YOLODataset
    from ultralytics.data.utils import check_det_dataset

    info = check_det_dataset(str(root / "yolo" / "data.yaml"))
    out = {"nc": info["nc"], "names": info["names"]}
    for split in ("train", "val", "test"):
        if info.get(split):
            ds = YOLODataset(img_path=info[split], data=info, task="detect", imgsz=640, augment=False)
            coco = read_json(root / "coco" / f"{split}.json", "a COCO file")
            out[split] = {"images": len(ds.labels), "boxes": int(sum(len(lb["cls"]) for lb in ds.labels)),
                          "coco_annotations": len(coco["annotations"])}
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m binpick.experiments.outside_tools DATASET", file=sys.stderr)
        return 2
    root = Path(argv[0])
    report = {}
    for name, check in (("pycocotools", check_pycocotools), ("ultralytics", check_ultralytics)):
        try:
            report[name] = check(root)
        except ImportError as e:
            report[name] = {"skipped": f"not installed here ({e.name})"}
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
