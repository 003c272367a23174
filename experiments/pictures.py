"""Pictures of a scene for people: RGB with labels and the chosen grasp, depth, segmentation, view."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np

from binpick.controllers.start_pose import make_scene
from binpick.sim.camera import Frame
from binpick.sim.labels import PartLabel

DEPTH_SPAN_M = 0.03  # depth pictures span this much above the dominant surface (nearer saturates)


def depth_image(depth: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB colour map of a depth image (near = bright), from the nearest pixels to the
    dominant surface (the tray floor, the belt), so that small parts stand out; missing depth (0) is black."""
    valid = np.isfinite(depth) & (depth > 0)
    H, W = depth.shape
    centre = depth[H // 4:3 * H // 4, W // 4:3 * W // 4]
    centre = centre[np.isfinite(centre) & (centre > 0)]
    if not valid.any():
        lo, hi = 0.0, 1.0
    else:
        hi = float(np.median(centre)) if centre.size else float(np.median(depth[valid]))
        lo = min(max(float(np.percentile(depth[valid], 0.5)), hi - DEPTH_SPAN_M), hi - 0.01)
    scaled = np.clip((hi - depth) / max(hi - lo, 1e-6), 0, 1)
    out = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_VIRIDIS)[..., ::-1].copy()
    out[~valid] = 0
    return out


def segmentation_image(seg: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB: one fixed colour per instance, black background."""
    rng = np.random.default_rng(0)
    palette = rng.integers(60, 255, size=(max(int(seg.max()) + 1, 1), 3)).astype(np.uint8)
    out = np.zeros((*seg.shape, 3), np.uint8)
    out[seg >= 0] = palette[seg[seg >= 0]]
    return out


def labelled_rgb(frame: Frame, labels: list[PartLabel], chosen: tuple[float, float, float, float] | None) -> np.ndarray:
    """RGB with each visible part's box and grasp centre; the chosen grasp (u, v, angle, width_px) in red."""
    img = np.ascontiguousarray(frame.rgb.copy())
    for lab in labels:
        if lab.box is None:
            continue
        x0, y0, x1, y1 = lab.box
        colour = (255, 200, 0) if lab.is_small else (0, 200, 255)
        cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), colour, 1)
        cv2.circle(img, tuple(int(round(c)) for c in lab.center_uv), 2, (0, 255, 0), -1)
    if chosen is not None:
        u, v, angle, width = chosen
        d = 0.5 * width * np.array([np.cos(angle), np.sin(angle)])
        p0 = (int(round(u - d[0])), int(round(v - d[1])))
        p1 = (int(round(u + d[0])), int(round(v + d[1])))
        cv2.line(img, p0, p1, (255, 0, 0), 2)
        cv2.circle(img, (int(round(u)), int(round(v))), 3, (255, 0, 0), -1)
    return img


def proposals_image(frame: Frame, candidates, top: int = 5) -> np.ndarray:
    """RGB with the ground-truth boxes (thin green), the first `top` candidates' boxes (blue, with
    class and score), masks (tinted) and grasp rectangles (magenta), and the best candidate's jaw
    (red line: centre and opening)."""
    from binpick.sim.classes import CLASS_NAMES

    img = np.ascontiguousarray(frame.rgb.copy())
    for lab in frame.labels or ():
        if lab.box is not None:
            x0, y0, x1, y1 = lab.box
            cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), (0, 200, 0), 1)
    for c in reversed(candidates[:top]):
        if c.mask is not None:
            img[c.mask] = (0.6 * img[c.mask] + 0.4 * np.array([0, 120, 255])).astype(np.uint8)
        if c.rect is not None:
            cv2.polylines(img, [np.round(c.rect).astype(np.int32)], True, (255, 0, 255), 1, cv2.LINE_AA)
        if c.box is not None:
            x0, y0, x1, y1 = (int(round(b)) for b in c.box)
            cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), (40, 120, 255), 1)
            name = CLASS_NAMES[c.class_id] if 0 <= c.class_id < len(CLASS_NAMES) else "?"
            score = c.score if c.confidence is None else c.confidence
            cv2.putText(img, f"{name} {score:.2f}", (x0, max(y0 - 3, 10)), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                        (40, 120, 255), 1, cv2.LINE_AA)
    if candidates:
        best = candidates[0]
        return labelled_rgb(dataclasses.replace(frame, rgb=img), [], (best.u, best.v, best.angle, best.width_px))
    return img


PROPOSALS_LEGEND = (("true box", (0, 200, 0)), ("candidate box, class, score", (40, 120, 255)),
                    ("candidate mask", (0, 120, 255)), ("grasp rectangle", (255, 0, 255)),
                    ("executed jaw: centre, opening", (255, 0, 0)))
"""What proposals_image draws, in its colours (RGB)."""


def contact_sheet(images: list[np.ndarray], titles: list[str], cols: int = 2,
                  legend: tuple[tuple[str, tuple[int, int, int]], ...] = ()) -> np.ndarray:
    """Tile equally sized RGB images with a title bar each; `legend`: (text, RGB colour) pairs in a strip
    below."""
    h, w = images[0].shape[:2]
    rows = (len(images) + cols - 1) // cols
    strip = 24 if legend else 0
    sheet = np.full((rows * (h + 24) + strip, cols * w, 3), 255, np.uint8)
    x = 6
    for text, colour in legend:
        y = rows * (h + 24) + 12
        cv2.rectangle(sheet, (x, y - 5), (x + 14, y + 5), colour, -1)
        cv2.putText(sheet, text, (x + 19, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
        x += 19 + cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.42, 1)[0][0] + 16
    for k, (img, title) in enumerate(zip(images, titles, strict=True)):
        r, c = divmod(k, cols)
        tile = cv2.resize(img, (w, h)) if img.shape[:2] != (h, w) else img
        y = r * (h + 24)
        sheet[y + 24:y + 24 + h, c * w:(c + 1) * w] = tile
        cv2.putText(sheet, title, (c * w + 6, y + 17), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    return sheet


def observe_labelled(scene) -> tuple[Frame, np.ndarray]:
    """The scene camera's frame and its RGB with labels and the oracle's chosen grasp drawn."""
    from binpick.detector.oracle import OracleProposer
    from binpick.sim.observation import capture

    obs, truth, frame = capture(scene)
    best = next(iter(OracleProposer().propose(obs, truth)), None)
    chosen = (best.u, best.v, best.angle, best.width_px) if best else None
    return frame, labelled_rgb(frame, list(truth.labels), chosen)


def scene_gallery(scene_ids: list[str], seed: int) -> np.ndarray:
    """One row per scene: the scene camera's RGB (labelled, with the oracle's grasp), its depth, the view."""
    from binpick.sim.config import scene_config
    from binpick.sim.spec_build import VIEW_CAMERA

    images, titles = [], []
    for scene_id in scene_ids:
        scene = make_scene(scene_config(scene_id))
        scene.reset(seed)
        frame, labelled = observe_labelled(scene)
        images += [labelled, depth_image(frame.depth), scene.renderer.rgb(VIEW_CAMERA)]
        titles += [f"{scene_id}: {scene.camera} camera RGB", f"{scene_id}: depth", f"{scene_id}: view"]
        scene.close()
    return contact_sheet(images, titles, cols=3)


def write_png(path: Path, rgb: np.ndarray) -> None:
    if not cv2.imwrite(str(path), rgb[..., ::-1]):
        raise OSError(f"could not write {path}")
