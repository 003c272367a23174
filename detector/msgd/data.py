"""Grasp-rectangle samples from `binpick datagen` datasets (the Cornell-style rectangles of every
labeled part), and S4's 5-fold splits.

A sample: image (C, S, S) float (RGB [0, 1], plus the depth channel for RGB-D) and rectangles
(G, 5): centre x, y, w (along the jaw), h px, theta [0, pi).  Crops of S px hold at least one
rectangle centre; flips follow (a mirror maps theta to pi - theta).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch

from binpick.detector import dataset
from binpick.detector.evaluation import rect_angle
from binpick.detector.msgd.model import depth_channel
from binpick.sim.errors import ConfigError

SPLIT_BY = ("image", "object")


def rect_params(corners: np.ndarray) -> np.ndarray:
    """(4, 2) corners (first edge along the jaw) -> (5,) x, y, w, h, theta."""
    c = np.asarray(corners, dtype=float)
    return np.array([*c.mean(0), np.linalg.norm(c[1] - c[0]), np.linalg.norm(c[3] - c[0]), rect_angle(c)])


def frame_rects(rec: dict) -> np.ndarray:
    """(G, 5) rectangles of a frame record's labeled parts."""
    K = np.array(rec["K"])
    rows = [rect_params(r) for lab in rec["labels"] if lab["labeled"]
            for r in dataset.grasp_rectangles(dataset.label_from_record(lab), K)]
    return np.array(rows, np.float32).reshape(-1, 5)


def folds(roots: list[Path], n_folds: int, fold: int, split_by: str, seed: int = 0):
    """S4's cross-validation over every frame of the datasets: (train, test) lists of (root, frame id).
    image: sequences dealt into n_folds sets at random; object: part types dealt so, a frame going
    with the type of its first labeled part (Cornell's object-wise split; meant for one part per frame)."""
    if split_by not in SPLIT_BY:
        raise ConfigError(f"unknown split {split_by!r}; valid: {', '.join(SPLIT_BY)}")
    if not 0 <= fold < n_folds or n_folds < 2:
        raise ConfigError(f"need n_folds >= 2 and fold in 0 .. n_folds - 1, got fold {fold} of {n_folds}")
    frames = [(root, fid) for root in roots for split in dataset.read_splits(root).values() for fid in split]
    if split_by == "image":
        key_of = {f: f"{f[0]}:{f[1].rsplit('_', 1)[0]}" for f in frames}
    else:
        key_of = {}
        for root, fid in frames:
            labs = [lab for lab in dataset.read_record(root, fid)["labels"] if lab["labeled"]]
            if labs:
                key_of[(root, fid)] = labs[0]["type_name"]
        frames = [f for f in frames if f in key_of]
    keys = sorted(set(key_of.values()))
    if len(keys) < n_folds:
        raise ConfigError(f"{len(keys)} {split_by}-wise groups cannot fill {n_folds} folds")
    order = np.random.default_rng(seed).permutation(len(keys))
    fold_of = {keys[i]: k % n_folds for k, i in enumerate(order)}
    test = [f for f in frames if fold_of[key_of[f]] == fold]
    train = [f for f in frames if fold_of[key_of[f]] != fold]
    return sorted(train), sorted(test)


def network_input(rgb: np.ndarray, depth: np.ndarray | None) -> np.ndarray:
    """(C, H, W) float32: RGB in [0, 1] and, when depth is given, the depth channel."""
    x = rgb.astype(np.float32).transpose(2, 0, 1) / 255.0
    return x if depth is None else np.concatenate([x, depth_channel(depth)[None]], 0)


class RectSamples:
    """Frames (root, frame id) in memory (RGB uint8, the depth channel float16), sampled into crops
    with flips."""

    def __init__(self, frames: list[tuple[Path, str]], rgbd: bool, crop: int = 320, seed: int = 0) -> None:
        if not frames:
            raise dataset.DatasetError("no frames to train on")
        self.crop, self.rng = crop, np.random.default_rng(seed)
        self.rgb, self.depth, self.rects = [], [], []
        for root, fid in frames:
            rec = dataset.read_record(root, fid)
            rgb = cv2.imread(str(root / "rgb" / f"{fid}.png"), cv2.IMREAD_COLOR)
            depth = cv2.imread(str(root / "depth" / f"{fid}.png"), cv2.IMREAD_UNCHANGED)
            if rgb is None or depth is None:
                raise dataset.DatasetError(f"frame {fid} of {root}: rgb or depth image missing")
            rects = frame_rects(rec)
            if len(rects) == 0:
                continue
            self.rgb.append(rgb[..., ::-1].copy())
            self.depth.append(depth_channel(depth.astype(np.float32) / 1000.0).astype(np.float16) if rgbd else None)
            self.rects.append(rects)
        if not self.rgb:
            raise dataset.DatasetError("the frames hold no labeled part to train on")
        H, W = self.rgb[0].shape[:2]
        if min(H, W) < crop:
            raise ConfigError(f"crop {crop} px is larger than the {W}x{H} frames")

    def __len__(self) -> int:
        return len(self.rgb)

    def sample(self) -> tuple[torch.Tensor, torch.Tensor]:
        i = int(self.rng.integers(len(self)))
        rects = self.rects[i]
        S, (H, W) = self.crop, self.rgb[i].shape[:2]
        cx, cy = rects[self.rng.integers(len(rects)), :2] + self.rng.uniform(-S / 3, S / 3, 2)
        x0 = int(np.clip(cx - S / 2, 0, W - S))
        y0 = int(np.clip(cy - S / 2, 0, H - S))
        crop = self.rgb[i][y0:y0 + S, x0:x0 + S].astype(np.float32).transpose(2, 0, 1) / 255.0
        if self.depth[i] is not None:
            crop = np.concatenate([crop, self.depth[i][None, y0:y0 + S, x0:x0 + S].astype(np.float32)], 0)
        r = rects - np.array([x0, y0, 0, 0, 0], np.float32)
        r = r[(r[:, 0] >= 0) & (r[:, 0] < S) & (r[:, 1] >= 0) & (r[:, 1] < S)]
        if self.rng.random() < 0.5:
            crop, r = crop[:, :, ::-1], r * np.array([-1, 1, 1, 1, -1], np.float32) + np.array([S, 0, 0, 0, np.pi],
                                                                                                   np.float32)
        if self.rng.random() < 0.5:
            crop, r = crop[:, ::-1], r * np.array([1, -1, 1, 1, -1], np.float32) + np.array([0, S, 0, 0, np.pi],
                                                                                               np.float32)
        r[:, 4] %= np.pi
        return torch.from_numpy(np.ascontiguousarray(crop)), torch.from_numpy(np.ascontiguousarray(r))

    def batch(self, n: int) -> tuple[torch.Tensor, list[torch.Tensor]]:
        samples = [self.sample() for _ in range(n)]
        return torch.stack([s[0] for s in samples]), [s[1] for s in samples]
