"""On-disk dataset layout of `binpick datagen`, its label exports and its reader.

DIR/
  config.json                 what generated it (scene, config, seed, frames, splits)
  splits.json                 frame ids per split (whole sequences per split)
  rgb/ID.png                  RGB, 8-bit
  depth/ID.png                depth, uint16 millimetres (0 = no depth)
  depth_f32/ID.npy            depth, float32 metres (optional)
  masks/ID.png                instance ids, uint16, 0 = background, k = instance k-1
  frames/ID.json              intrinsics, camera pose, time, sequence, labels (written last)
  coco/SPLIT.json             COCO detection + RLE masks, with grasp fields per annotation
  yolo/data.yaml, yolo/images/SPLIT/ID.png, yolo/labels/SPLIT/ID.txt   (Ultralytics layout)
  cornell/SPLIT/IDcpos.txt    Cornell grasp rectangles, four corners per rectangle

Frame id: "SSSSSS_KK" (sequence, index in sequence).  Label policy (S0): parts with less
than 35% of their silhouette visible are not labeled.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from binpick.sim.camera import Frame
from binpick.sim.catalog import CLASS_NAMES
from binpick.sim.errors import DatasetError
from binpick.sim.files import read_json, write_bytes_atomic, write_json_atomic, write_text_atomic
from binpick.sim.labels import PartLabel
from binpick.sim.robot import JAW_MARGIN_M, PAD_SIZE_M

SPLITS = ("train", "val", "test")
MIN_LABELED_VISIBILITY = 0.35
FREE_JAW_RECT_ANGLES = np.deg2rad([0.0, 45.0, 90.0, 135.0])


def frame_id(sequence: int, index: int) -> str:
    return f"{sequence:06d}_{index:02d}"


def is_labeled(label: PartLabel) -> bool:
    return label.box is not None and label.visibility >= MIN_LABELED_VISIBILITY


def executed_rectangle(center, angle: float, width_px: float, px_per_m: float) -> np.ndarray:
    """(4, 2) corners of the grasp the executor performs: the jaw opened JAW_MARGIN_M beyond a
    part `width_px` wide on each side, one pad (PAD_SIZE_M[1]) across."""
    return rectangle_corners(center, angle, width_px + 2 * JAW_MARGIN_M * px_per_m, PAD_SIZE_M[1] * px_per_m)


def grasp_rectangles(label: PartLabel, K: np.ndarray) -> list[np.ndarray]:
    """Grasp rectangles (each (4, 2) px corners) of a part: jaw across it, opened as executed."""
    px_per_m = K[0, 0] / label.center_depth
    angles = FREE_JAW_RECT_ANGLES if label.free_jaw else [label.angle]
    return [executed_rectangle(label.center_uv, a, label.width_px, px_per_m) for a in angles]


def label_from_record(d: dict) -> PartLabel:
    """The PartLabel of one entry of a frame record's "labels" (which adds a "labeled" flag)."""
    return PartLabel.from_dict({k: v for k, v in d.items() if k != "labeled"})


def rectangle_corners(center: np.ndarray, angle: float, length: float, height: float) -> np.ndarray:
    """(4, 2) corners of a rotated rectangle: `length` along `angle`, `height` across."""
    a = np.array([np.cos(angle), np.sin(angle)]) * length / 2
    b = np.array([-np.sin(angle), np.cos(angle)]) * height / 2
    c = np.asarray(center, dtype=float)
    return np.array([c - a - b, c + a - b, c + a + b, c - a + b])


# ---- writing one frame ----------------------------------------------------------------
def write_frame(root: Path, fid: str, frame: Frame, labels: list[PartLabel], sequence: int, split: str,
                float_depth: bool = False, camera: str | None = None, origin: dict | None = None) -> None:
    """Write the images of a frame, then its JSON (the JSON marks the frame complete).  origin: the scene id,
    scene seed and seed stream the frame's scene came from."""
    depth_mm = np.where(np.isfinite(frame.depth), np.round(frame.depth * 1000.0), 0).clip(0, 65535)
    _imwrite(root / "rgb" / f"{fid}.png", frame.rgb[..., ::-1], _RGB_PNG)
    _imwrite(root / "depth" / f"{fid}.png", depth_mm.astype(np.uint16))
    _imwrite(root / "masks" / f"{fid}.png", (frame.seg + 1).astype(np.uint16))
    if float_depth:
        np.save(root / "depth_f32" / f"{fid}.npy", frame.depth.astype(np.float32))
    record = {
        "id": fid, "sequence": sequence, "split": split, "width": frame.shape[1], "height": frame.shape[0],
        "K": frame.K.tolist(), "T_world_camera": frame.T_world_camera.tolist(), "time": frame.time,
        "camera": camera, **(origin or {}),
        "labels": [dict(lab.to_dict(), labeled=is_labeled(lab)) for lab in labels],
    }
    # Not fsync'ed, as its images are not (a lost machine can lose both, a killed run neither): syncing the record
    # alone promised nothing and cost 3-4 ms a frame.
    write_json_atomic(root / "frames" / f"{fid}.json", record, indent=None, sync=False)


def read_image(root: Path, kind: str, fid: str, flags: int = cv2.IMREAD_UNCHANGED) -> np.ndarray:
    """A frame's image (kind: rgb, depth or masks); a missing or damaged one is one DatasetError naming it
    (decoded from its bytes, so OpenCV prints no warning of its own)."""
    path = root / kind / f"{fid}.png"
    data = np.fromfile(path, np.uint8) if path.is_file() else np.zeros(0, np.uint8)
    img = cv2.imdecode(data, flags) if data.size else None
    if img is None:
        raise DatasetError(f"frame {fid}: {kind}/{fid}.png is missing or unreadable ({path}); rerun datagen with "
                           f"--resume after deleting frames/{fid}.json")
    return img


# A camera image's noise leaves zlib's string matching nothing to find: Huffman coding alone writes the same
# pixels smaller, and faster.
_RGB_PNG = (cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY)


def _imwrite(path: Path, img: np.ndarray, params: tuple[int, ...] = ()) -> None:
    if not cv2.imwrite(str(path), img, params):
        raise OSError(f"could not write {path}")


def make_dirs(root: Path, float_depth: bool) -> None:
    for sub in ("rgb", "depth", "masks", "frames", *(("depth_f32",) if float_depth else ())):
        (root / sub).mkdir(parents=True, exist_ok=True)


# ---- reading ------------------------------------------------------------------------
def read_config(root: Path) -> dict:
    path = root / "config.json"
    if not path.is_file():
        raise DatasetError(f"{root} is not a binpick dataset (no config.json); make one with `binpick datagen`")
    return read_json(path, "a dataset config")


def read_splits(root: Path) -> dict[str, list[str]]:
    read_config(root)
    path = root / "splits.json"
    if not path.is_file():
        raise DatasetError(f"{root} has no splits.json: the dataset is unfinished; rerun datagen with --resume")
    splits = read_json(path, "a dataset's splits", hint="; rerun datagen with --resume")
    if not all(isinstance(ids, list) and all(isinstance(i, str) for i in ids) for ids in splits.values()):
        raise DatasetError(f"{path} is not a dataset's splits (split: list of frame ids); rerun datagen with --resume")
    return splits


def split_ids(root: Path, split: str) -> list[str]:
    splits = read_splits(root)
    if split not in splits:
        valid = [s for s in SPLITS if s in splits] + sorted(set(splits) - set(SPLITS))
        raise DatasetError(f"unknown split {split!r}; valid: {', '.join(valid)}")
    return splits[split]


def training_record(frames: list[tuple[Path, str]]) -> list[dict]:
    """What a weights file records of its training data: per dataset its folder name, the seed stream of
    its scenes and the scenes trained on (scene key, sim.config.scene_key -> sorted scene seeds; frames
    made before datagen recorded their scene have none)."""
    out: dict[str, dict[str, set[int]]] = {}
    for root, fid in frames:
        scenes = out.setdefault(Path(root).name, {})
        rec = read_record(Path(root), fid)
        if "scene_seed" in rec:
            scenes.setdefault(rec["scene_key"], set()).add(rec["scene_seed"])
    return [{"dataset": name, "seed_stream": "datagen: [seed, 0x5EED, split, index]",
             "scenes": {k: sorted(v) for k, v in scenes.items()}} for name, scenes in out.items()]


FRAME_KEYS = ("id", "sequence", "width", "height", "K", "T_world_camera", "time", "labels")


def read_record(root: Path, fid: str) -> dict:
    path = root / "frames" / f"{fid}.json"
    if not path.is_file():
        raise DatasetError(f"frame {fid} is listed but {path} is missing")
    rec = read_json(path, "a frame record", hint="; rerun datagen with --resume")
    missing = [k for k in FRAME_KEYS if k not in rec]
    if missing:
        raise DatasetError(f"{path} is not a frame record (no {', '.join(missing)}); rerun datagen with --resume")
    return rec


def load_frame(root: Path, fid: str, rec: dict | None = None) -> Frame:
    """A Frame read back from disk, carrying its ground-truth labels (depth in 1 mm steps); rec: its record,
    where the caller has read it already."""
    rec = read_record(root, fid) if rec is None else rec
    rgb = read_image(root, "rgb", fid, cv2.IMREAD_COLOR)
    depth = read_image(root, "depth", fid)
    mask = read_image(root, "masks", fid)
    for name, img in (("rgb", rgb), ("depth", depth), ("masks", mask)):
        if img.shape[:2] != (rec["height"], rec["width"]):
            raise DatasetError(f"frame {fid}: {name} image is {img.shape[1]}x{img.shape[0]}, "
                               f"labels say {rec['width']}x{rec['height']}")
    f32 = root / "depth_f32" / f"{fid}.npy"
    depth_m = np.load(f32) if f32.exists() else depth.astype(np.float32) / 1000.0
    return Frame(rgb=rgb[..., ::-1].copy(), depth=depth_m, seg=mask.astype(np.int32) - 1,
                 K=np.array(rec["K"]), T_world_camera=np.array(rec["T_world_camera"]), time=rec["time"],
                 labels=tuple(label_from_record(lab) for lab in rec["labels"] if lab["labeled"]))


# ---- exports ------------------------------------------------------------------------
def _rle(mask: np.ndarray) -> dict:
    """COCO's run-length encoding of an (H, W) bool mask (column-major runs); a mask that is the transpose of a
    C-ordered array (as export_coco makes them) is encoded without a copy."""
    from faster_coco_eval.core import mask as mask_utils

    rle = mask_utils.encode(np.asfortranarray(mask.view(np.uint8)))
    return {"size": [int(x) for x in rle["size"]], "counts": rle["counts"].decode("ascii")}


def coco_categories() -> list[dict]:
    return [{"id": i + 1, "name": n, "supercategory": "part"} for i, n in enumerate(CLASS_NAMES)]


def export_coco(root: Path, split: str, ids: list[str]) -> dict:
    """COCO JSON of a split (category id = class id + 1), with grasp fields per annotation."""
    images, annotations = [], []
    for image_id, fid in enumerate(ids, start=1):
        rec = read_record(root, fid)
        images.append({"id": image_id, "file_name": f"rgb/{fid}.png", "width": rec["width"], "height": rec["height"],
                       "frame": fid, "sequence": rec["sequence"]})
        masks_T = np.ascontiguousarray(read_image(root, "masks", fid).T)  # (W, H): each (masks_T == i).T is
        # column-major, as COCO's run-length encoding reads a mask; the ids are instance + 1, 0 for none
        K = np.array(rec["K"])
        for lab_d in rec["labels"]:
            if lab_d["box"] is None:
                continue
            lab = label_from_record(lab_d)
            x0, y0, x1, y1 = lab.box
            inst = (masks_T == lab.instance + 1).T
            if not lab_d["labeled"]:  # under 35% visible: an ignore region (a box there is no hit and no false box)
                annotations.append({"id": len(annotations) + 1, "image_id": image_id, "category_id": lab.class_id + 1,
                                    "bbox": [x0, y0, x1 - x0, y1 - y0], "area": int(inst.sum()), "iscrowd": 1,
                                    "ignore": 1, "instance": lab.instance, "visibility": lab.visibility})
                continue
            annotations.append({
                "id": len(annotations) + 1, "image_id": image_id, "category_id": lab.class_id + 1,
                "bbox": [x0, y0, x1 - x0, y1 - y0], "area": int(inst.sum()), "iscrowd": 0,
                "segmentation": _rle(inst), "instance": lab.instance, "part_type": lab.type_name,
                "rho": lab.area_ratio, "small": lab.is_small, "visibility": lab.visibility,
                "occlusion": lab.occlusion, "grasp_center": [float(x) for x in lab.center_uv],
                "grasp_angle": lab.angle, "grasp_width_px": lab.width_px,
                "grasp_rects": [r.round(2).tolist() for r in grasp_rectangles(lab, K)],
            })
    coco = {"info": {"description": f"binpick {split}", "version": "1"}, "images": images,
            "annotations": annotations, "categories": coco_categories()}
    (root / "coco").mkdir(exist_ok=True)
    write_json_atomic(root / "coco" / f"{split}.json", coco, indent=None)
    return coco


def export_yolo(root: Path, splits: dict[str, list[str]]) -> None:
    """Ultralytics layout: images/SPLIT, labels/SPLIT (class cx cy w h, normalised), data.yaml."""
    yolo = root / "yolo"
    for split, ids in splits.items():
        (yolo / "images" / split).mkdir(parents=True, exist_ok=True)
        (yolo / "labels" / split).mkdir(parents=True, exist_ok=True)
        for fid in ids:
            rec = read_record(root, fid)
            W, H = rec["width"], rec["height"]
            lines = []
            for lab in rec["labels"]:
                if lab["labeled"]:
                    x0, y0, x1, y1 = lab["box"]
                    lines.append(f"{lab['class_id']} {(x0 + x1) / 2 / W:.6f} {(y0 + y1) / 2 / H:.6f} "
                                 f"{(x1 - x0) / W:.6f} {(y1 - y0) / H:.6f}")
            write_text_atomic(yolo / "labels" / split / f"{fid}.txt", "\n".join(lines) + ("\n" if lines else ""))
            dst = yolo / "images" / split / f"{fid}.png"
            if not dst.exists():
                try:
                    os.link(root / "rgb" / f"{fid}.png", dst)
                except OSError:
                    write_bytes_atomic(dst, (root / "rgb" / f"{fid}.png").read_bytes())
    names = "\n".join(f"  {i}: {n}" for i, n in enumerate(CLASS_NAMES))
    entries = "\n".join(f"{s}: images/{s}" for s in splits)
    # No `path:` key: Ultralytics then takes the folder of data.yaml as the root, so a copied or moved dataset
    # still points at its own images.
    write_text_atomic(yolo / "data.yaml", f"{entries}\nnames:\n{names}\n")


def export_cornell(root: Path, split: str, coco: dict) -> None:
    """Cornell-style positive grasp rectangles of a split, from its COCO annotations' grasp_rects:
    four 'x y' corner lines per rectangle."""
    out = root / "cornell" / split
    out.mkdir(parents=True, exist_ok=True)
    rects: dict[int, list] = {im["id"]: [] for im in coco["images"]}
    for a in coco["annotations"]:
        rects[a["image_id"]].extend(a.get("grasp_rects", ()))  # ignore regions have none
    for im in coco["images"]:
        lines = [f"{x:.2f} {y:.2f}" for rect in rects[im["id"]] for x, y in rect]
        write_text_atomic(out / f"{im['frame']}cpos.txt", "\n".join(lines) + ("\n" if lines else ""))


def read_cornell(path: Path) -> list[np.ndarray]:
    """Rectangles (each (4, 2)) of a Cornell cpos file."""
    values = np.loadtxt(path, ndmin=2) if path.stat().st_size else np.zeros((0, 2))
    if len(values) % 4:
        raise DatasetError(f"{path} has {len(values)} corner lines, not a multiple of 4")
    return [values[i:i + 4] for i in range(0, len(values), 4)]
