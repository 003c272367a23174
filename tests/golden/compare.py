"""How the golden rows and frames are compared: exactly where a value is discrete, within rounding where it is a
float, within a few pixels where it counts the pixels of a part's edge.

The same code and seed give floats that differ in their last digits on CPUs whose numpy, OpenBLAS and oneDNN
kernels run with other SIMD widths (AVX2 against AVX-512): seen between two such machines, at most 4e-8 relative
in the oracle's rows and 8e-6 in a learned proposer's, and a few pixels at the edges of parts that settled a
fraction of a micrometre apart.  A change of behaviour moves a value much further, or changes a discrete one."""

from __future__ import annotations

import numpy as np

REL, ABS = 1e-4, 1e-9  # floats: relative, and absolute near 0
EDGE_COUNTS = {"full_px", "visible_px"}  # a part's pixels: within max(EDGE_PX, EDGE_SHARE of the count)
EDGE_RATIOS = {"visibility", "area_ratio"}  # ratios of such counts: within EDGE_SHARE of the value
EDGE_BOXES = {"box"}  # a part's pixel box: each side within EDGE_PX
EDGE_PX, EDGE_SHARE = 3, 0.02
BLOCKS = (12, 16)  # an image's summary: the mean of each of 12 x 16 blocks
RGB_LEVELS = 1.5  # a block's mean colour, levels of 255
DEPTH_MM = 0.5  # a block's mean depth over pixels with depth (a dataset's depth image: uint16 mm)
DEPTH_LOST = 0.01  # a block's share of pixels without depth
MASK_COVER = 0.01  # a block's share of pixels with a part


def _edge_count_close(want: float, got: float) -> bool:
    """Two counts of a part's pixels within what its edge may move."""
    return abs(want - got) <= max(EDGE_PX, EDGE_SHARE * abs(want))


def differing(want, got, path: str = "") -> list[str]:
    """The paths of the values of `got` that differ from `want` beyond the rules above (JSON-like values)."""
    key = path.rsplit(".", 1)[-1].split("[")[0]
    if isinstance(want, dict) and isinstance(got, dict):
        return [p for k in sorted(set(want) | set(got)) for p in differing(want.get(k), got.get(k), f"{path}.{k}")]
    if isinstance(want, list) and isinstance(got, list):
        if len(want) != len(got):
            return [path]
        if key in EDGE_BOXES and all(isinstance(v, (int, float)) for v in want + got):
            return [] if max(abs(a - b) for a, b in zip(want, got, strict=True)) <= EDGE_PX else [path]
        return [p for i, (a, b) in enumerate(zip(want, got, strict=True)) for p in differing(a, b, f"{path}[{i}]")]
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (want, got))
    if not numbers:
        return [] if want == got else [path]
    if key in EDGE_COUNTS:
        return [] if _edge_count_close(want, got) else [path]
    if key in EDGE_RATIOS:
        return [] if abs(want - got) <= EDGE_SHARE * max(abs(want), abs(got), 1e-12) else [path]
    if isinstance(want, int) and isinstance(got, int):
        return [] if want == got else [path]
    return [] if abs(want - got) <= max(REL * max(abs(want), abs(got)), ABS) else [path]


def block_means(values: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """(12, 16, ...) the mean of each block of an (H, W, ...) image, over its `valid` pixels where given (NaN
    where a block has none)."""
    H, W = values.shape[:2]
    valid = np.ones((H, W), bool) if valid is None else valid
    rows, cols = np.array_split(np.arange(H), BLOCKS[0]), np.array_split(np.arange(W), BLOCKS[1])
    out = np.full(BLOCKS + values.shape[2:], np.nan)
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            block = (slice(r[0], r[-1] + 1), slice(c[0], c[-1] + 1))
            if valid[block].any():
                out[i, j] = values[block][valid[block]].astype(float).mean(axis=0)
    return out


def image_summary(rgb: np.ndarray, depth_mm: np.ndarray, masks: np.ndarray) -> dict:
    """What the golden frames keep of a dataset frame's images (rgb (H, W, 3) uint8, depth (H, W) uint16 mm, 0
    where lost, masks (H, W) instance values): each block's mean colour, mean depth and share of pixels without
    depth and share of pixels with a part (rounded), and each mask value's pixel count."""
    has_depth = depth_mm > 0
    values, counts = np.unique(masks, return_counts=True)
    return {"rgb": np.round(block_means(rgb), 3).tolist(),
            "depth": np.round(np.nan_to_num(block_means(depth_mm, has_depth), nan=-1.0), 3).tolist(),
            "depth_lost": np.round(1 - block_means(has_depth.astype(float)), 4).tolist(),
            "mask_cover": np.round(block_means((masks > 0).astype(float)), 4).tolist(),
            "mask_counts": {str(int(v)): int(n) for v, n in zip(values, counts, strict=True)}}


def image_differences(want: dict, got: dict) -> list[str]:
    """The parts of image_summary(...) that differ beyond the rules above."""
    def apart(name: str, tol: float) -> bool:
        return np.abs(np.asarray(want[name]) - np.asarray(got[name])).max() > tol

    out = [name for name, tol in (("rgb", RGB_LEVELS), ("depth", DEPTH_MM), ("depth_lost", DEPTH_LOST))
           if apart(name, tol)]
    counts, counts_now = want["mask_counts"], got["mask_counts"]
    if apart("mask_cover", MASK_COVER) or set(counts) != set(counts_now) or not all(
            _edge_count_close(counts[k], counts_now[k]) for k in counts):
        out.append("masks")
    return out
