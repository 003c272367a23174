"""Training samples from a `binpick datagen` dataset: random crops and 2x2 mosaics at full
resolution (small parts keep their pixels), flips; boxes follow.  A model with an input_size trains on
frames resized to it, as it sees them at inference (infer.fitted).

A sample is (image (3, S, S) float [0, 1], labels (G,) long, objects (G, 8): box x0, y0, x1, y1
px, grasp centre u, v px, small 0/1 (rho < 0.01 in the full frame), instance id); `batch` pads
them into Targets.  Datasets made with `--sequence-length` > 1 also give pairs of consecutive
frames cut at the same window (S0's L_cons).  Labels are the model's class indices: the
position of the global class id in `class_ids`.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch

from binpick.detector import dataset
from binpick.detector.yolo.infer import fitted
from binpick.detector.yolo.loss import Targets
from binpick.sim.errors import ConfigError
from binpick.sim.labels import SMALL_AREA_RATIO

MIN_KEPT_FRACTION = 0.6  # a box cut by a crop is kept when this much of it remains
OBJECT_COLUMNS = 8  # box x0, y0, x1, y1, grasp centre u, v, small, instance


def dataset_class_ids(roots: list[Path], split: str = "train") -> tuple[int, ...]:
    """The global class ids labeled in the split of the datasets, sorted."""
    ids = {lab["class_id"] for root in roots for fid in dataset.split_ids(root, split)
           for lab in dataset.read_record(root, fid)["labels"] if lab["labeled"]}
    if not ids:
        raise dataset.DatasetError(f"split {split!r} of {', '.join(map(str, roots))} has no labeled parts")
    return tuple(sorted(ids))


class DetectionSamples:
    """Frames of one split of one or more datasets held in memory (RGB uint8 and boxes),
    sampled into crops.  class_ids: the global class ids the model detects, in its order."""

    def __init__(self, roots: list[Path], split: str, class_ids: tuple[int, ...], crop: int = 320,
                 mosaic: float = 0.5, seed: int = 0, input_size: tuple[int, int] | None = None) -> None:
        if crop % 32:
            raise ConfigError(f"crop must be a multiple of 32, got {crop}")
        if not 0.0 <= mosaic <= 1.0:
            raise ConfigError(f"mosaic probability must be in [0, 1], got {mosaic}")
        self.crop, self.mosaic = crop, mosaic
        self.rng = np.random.default_rng(seed)
        local = {c: i for i, c in enumerate(class_ids)}
        self.images, self.labels, self.objects, self.next_frame = [], [], [], []
        for root in roots:
            index_of = {}
            for fid in dataset.split_ids(root, split):
                rec = dataset.read_record(root, fid)
                img = cv2.imread(str(root / "rgb" / f"{fid}.png"), cv2.IMREAD_COLOR)
                if img is None:
                    raise dataset.DatasetError(f"frame {fid}: rgb/{fid}.png is missing or unreadable")
                labs = [lab for lab in rec["labels"] if lab["labeled"] and lab["class_id"] in local]
                index_of[fid] = len(self.images)
                seen = fitted(img[..., ::-1], input_size)
                sx, sy = seen.shape[1] / img.shape[1], seen.shape[0] / img.shape[0]
                self.images.append(np.ascontiguousarray(seen))
                self.labels.append(np.array([local[lab["class_id"]] for lab in labs], dtype=np.int64))
                rows = [[*lab["box"], *lab["center_uv"], lab["area_ratio"] < SMALL_AREA_RATIO, lab["instance"]]
                        for lab in labs]
                self.objects.append(np.array(rows, np.float32).reshape(-1, OBJECT_COLUMNS)
                                    * np.array([sx, sy, sx, sy, sx, sy, 1, 1], np.float32))
            for fid in index_of:  # the next frame of the same sequence, 1/30 s later
                seq, k = fid.rsplit("_", 1)
                self.next_frame.append(index_of.get(dataset.frame_id(int(seq), int(k) + 1), -1))
        if not self.images:
            raise dataset.DatasetError(f"split {split!r} of {', '.join(map(str, roots))} has no frames")
        if min(self.images[0].shape[:2]) < crop:
            raise ConfigError(f"crop {crop} px is larger than the {self.images[0].shape[1]}x"
                              f"{self.images[0].shape[0]} frames; use a smaller --imgsz")
        self.pair_starts = np.flatnonzero(np.array(self.next_frame) >= 0)

    def __len__(self) -> int:
        return len(self.images)

    @property
    def has_pairs(self) -> bool:
        return len(self.pair_starts) > 0

    def _window(self, i: int, size: int) -> tuple[int, int]:
        """Top-left corner of a crop of frame i; most crops are centred near a part."""
        objects = self.objects[i]
        H, W = self.images[i].shape[:2]
        if len(objects) and self.rng.random() < 0.9:
            b = objects[self.rng.integers(len(objects))]
            cx, cy = (b[0] + b[2]) / 2 + self.rng.uniform(-size / 3, size / 3), (b[1] + b[3]) / 2 + \
                self.rng.uniform(-size / 3, size / 3)
            return int(np.clip(cx - size / 2, 0, W - size)), int(np.clip(cy - size / 2, 0, H - size))
        return int(self.rng.integers(0, W - size + 1)), int(self.rng.integers(0, H - size + 1))

    def _crop(self, i: int, size: int, window: tuple[int, int] | None = None) -> tuple[np.ndarray, np.ndarray,
                                                                                          np.ndarray]:
        """Image crop, labels (G,) and objects (G, 8) in crop px."""
        img, labels, objects = self.images[i], self.labels[i], self.objects[i]
        x0, y0 = window or self._window(i, size)
        out = img[y0:y0 + size, x0:x0 + size]
        if len(objects) == 0:
            return out, labels, objects
        shifted = objects - np.array([x0, y0, x0, y0, x0, y0, 0, 0], np.float32)
        clipped = shifted.copy()
        clipped[:, :4] = shifted[:, :4].clip(0, size)
        area = (shifted[:, 2] - shifted[:, 0]) * (shifted[:, 3] - shifted[:, 1])
        kept = (clipped[:, 2] - clipped[:, 0]) * (clipped[:, 3] - clipped[:, 1]) >= MIN_KEPT_FRACTION * area
        return out, labels[kept], clipped[kept]

    @staticmethod
    def _flip(img: np.ndarray, objects: np.ndarray, flip_u: bool, flip_v: bool):
        S = img.shape[0]
        if flip_u:  # mirror u: x -> S - x for box corners (swapped) and centre
            img = img[:, ::-1]
            objects = objects[:, [2, 1, 0, 3, 4, 5, 6, 7]] * np.array([-1, 1, -1, 1, -1, 1, 1, 1], np.float32) \
                + np.array([S, 0, S, 0, S, 0, 0, 0], np.float32)
        if flip_v:  # mirror v
            img = img[::-1]
            objects = objects[:, [0, 3, 2, 1, 4, 5, 6, 7]] * np.array([1, -1, 1, -1, 1, -1, 1, 1], np.float32) \
                + np.array([0, S, 0, S, 0, S, 0, 0], np.float32)
        return img, objects

    @staticmethod
    def _tensors(img: np.ndarray, labels: np.ndarray, objects: np.ndarray):
        tensor = torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1).float() / 255.0
        return tensor, torch.from_numpy(labels.astype(np.int64)), torch.from_numpy(objects.astype(np.float32))

    def sample(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        S = self.crop
        if self.rng.random() < self.mosaic:
            half = S // 2
            canvas = np.zeros((S, S, 3), np.uint8)
            labels, objects = [], []
            for k in range(4):
                img, lab, obj = self._crop(int(self.rng.integers(len(self))), half)
                oy, ox = (k // 2) * half, (k % 2) * half
                canvas[oy:oy + half, ox:ox + half] = img
                labels.append(lab)
                objects.append(obj + np.array([ox, oy, ox, oy, ox, oy, 0, 0], np.float32))
            img, labels, objects = canvas, np.concatenate(labels), np.concatenate(objects).reshape(-1, OBJECT_COLUMNS)
        else:
            img, labels, objects = self._crop(int(self.rng.integers(len(self))), S)
        img, objects = self._flip(img, objects, self.rng.random() < 0.5, self.rng.random() < 0.5)
        return self._tensors(img, labels, objects)

    def pair(self) -> list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
        """Two consecutive frames of a sequence, cut at the same window and flipped alike."""
        i = int(self.pair_starts[self.rng.integers(len(self.pair_starts))])
        window = self._window(i, self.crop)
        flips = self.rng.random() < 0.5, self.rng.random() < 0.5
        out = []
        for j in (i, self.next_frame[i]):
            img, labels, objects = self._crop(j, self.crop, window)
            img, objects = self._flip(img, objects, *flips)
            out.append(self._tensors(img, labels, objects))
        return out

    def batch(self, n: int, pairs: int = 0) -> tuple[torch.Tensor, Targets]:
        """Images (n, 3, S, S) and their Targets, padded to the most objects in an image; the
        last 2 * pairs images are consecutive-frame pairs (Targets.pairs) where the data has them."""
        pairs = min(pairs, n // 2) if self.has_pairs else 0
        samples = [self.sample() for _ in range(n - 2 * pairs)]
        pair_index = []
        for _ in range(pairs):
            pair_index.append((len(samples), len(samples) + 1))
            samples.extend(self.pair())
        G = max(1, max(len(s[1]) for s in samples))
        labels = torch.zeros(n, G, dtype=torch.long)
        objects = torch.zeros(n, G, OBJECT_COLUMNS)
        valid = torch.zeros(n, G, dtype=torch.bool)
        for i, (_, lab, obj) in enumerate(samples):
            labels[i, :len(lab)], objects[i, :len(lab)], valid[i, :len(lab)] = lab, obj, True
        targets = Targets(labels=labels, boxes=objects[..., :4], valid=valid, centers=objects[..., 4:6],
                          small=objects[..., 6], instance=objects[..., 7].long(),
                          pairs=torch.tensor(pair_index, dtype=torch.long).reshape(-1, 2))
        return torch.stack([s[0] for s in samples]), targets
