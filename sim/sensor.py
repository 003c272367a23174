"""The camera's imperfections, applied to a rendered frame: depth noise and holes, RGB noise,
motion blur and radial lens distortion (SensorConfig).  Missing depth reads 0, as on a real sensor.

Every draw comes from the generator passed in (seeded from the trial seed by the scene).
"""

from __future__ import annotations

import cv2
import numpy as np

from binpick.sim.sensor_config import SensorConfig

EDGE_STEP_M = 0.004  # a depth step this large between neighbours marks a depth edge


def depth_edges(depth: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels beside a depth step larger than EDGE_STEP_M."""
    d = depth.astype(np.float32)
    grow = cv2.dilate(d, np.ones((3, 3), np.uint8))
    shrink = cv2.erode(d, np.ones((3, 3), np.uint8))
    return (grow - shrink) > EDGE_STEP_M


def distortion_maps(width: int, height: int, K: np.ndarray, k1: float) -> tuple[np.ndarray, np.ndarray]:
    """cv2.remap maps that turn a pinhole image into one with radial distortion k1 (Brown model)."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
    x, y = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    # For each distorted pixel, the undistorted source: invert x_d = x (1 + k1 r^2) by fixed-point steps.
    xu, yu = x.copy(), y.copy()
    for _ in range(5):
        r2 = xu * xu + yu * yu
        xu, yu = x / (1 + k1 * r2), y / (1 + k1 * r2)
    return (xu * K[0, 0] + K[0, 2]).astype(np.float32), (yu * K[1, 1] + K[1, 2]).astype(np.float32)


def apply_sensor(rgb: np.ndarray, depth: np.ndarray, seg: np.ndarray, K: np.ndarray, config: SensorConfig,
                 rng: np.random.Generator, shiny: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """Degrade one frame.  rgb (H, W, 3) uint8, depth (H, W) float32 m, seg (H, W) int32; shiny: (H, W)
    bool pixels of specular parts.  Returns new (rgb, depth, seg); the segmentation stays exact
    (it is the label) apart from the lens distortion every image shares."""
    rgb, depth, seg = rgb.copy(), depth.copy(), seg.copy()
    H, W = depth.shape
    if config.distortion_k1:
        mx, my = distortion_maps(W, H, K, config.distortion_k1)
        rgb = cv2.remap(rgb, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        depth = cv2.remap(depth, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        seg = cv2.remap(seg, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=-1)
        if shiny is not None:
            shiny = cv2.remap(shiny.astype(np.uint8), mx, my, cv2.INTER_NEAREST) > 0
    if config.blur_px > 1:
        kernel = np.full((1, config.blur_px), 1.0 / config.blur_px, np.float32)
        rgb = cv2.filter2D(rgb, -1, kernel, borderType=cv2.BORDER_REPLICATE)
    if config.rgb_noise or config.rgb_shot:
        level = rgb.astype(np.float32)
        sigma = (np.sqrt(config.rgb_noise**2 + config.rgb_shot * level) if config.rgb_shot  # read and shot noise,
                 else np.sqrt(np.float32(config.rgb_noise**2)))  # 8-bit levels (read noise alone: one sigma)
        noisy = rng.standard_normal(rgb.shape).astype(np.float32)  # level + noise * sigma, in place
        noisy *= sigma
        noisy += level
        rgb = np.clip(np.round(noisy, out=noisy), 0, 255, out=noisy).astype(np.uint8)
    valid = np.isfinite(depth) & (depth > 0)
    missing = np.zeros_like(valid)
    if config.edge_dropout:
        missing |= depth_edges(np.where(valid, depth, 0)) & (rng.uniform(size=depth.shape) < config.edge_dropout)
    if config.specular_dropout and shiny is not None:
        missing |= shiny & (rng.uniform(size=depth.shape) < config.specular_dropout)
    if config.depth_noise:
        sigma = config.depth_noise * np.power(depth, config.depth_noise_power, where=valid, out=np.zeros_like(depth))
        depth = depth + rng.standard_normal(depth.shape).astype(np.float32) * sigma
    depth[missing] = 0.0
    return rgb, depth.astype(np.float32), seg
