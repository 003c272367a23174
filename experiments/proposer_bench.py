"""The whole proposer beside its network (`binpick bench --detectors`): each shipped YOLO-family proposer, its
shipped weights on frames of the scene it was trained for, the median time of `propose()` (preprocessing,
network, decoding, support plane, masks, grasp stage) beside the median time of its network alone on the
same input, on the same backend."""

from __future__ import annotations

import time

import numpy as np
import torch

from binpick.controllers.start_pose import make_scene
from binpick.detector.proposer import make_proposer
from binpick.detector.yolo.infer import fitted, network_input
from binpick.sim.config import scene_config
from binpick.sim.observation import capture

SHIPPED = (("yolov8-n", "bin-dense-v0"), ("yolov8-p2-n", "bin-dense-v0"), ("soe-yolov8-n", "bin-dense-v0"),
           ("csam-yolo", "bits-v0"), ("yolox-shrink", "household-v0"), ("yolox", "household-v0"),
           ("bag-suction", "bags-v0"))


def _frames(scene_id: str, count: int) -> list:
    scene = make_scene(scene_config(scene_id))
    try:
        out = []
        for seed in range(count):
            scene.reset(seed)
            out.append(capture(scene, labels=False)[0])
        return out
    finally:
        scene.close()


@torch.no_grad()
def bench_proposers(frames: int = 3, repeats: int = 5, backend: str = "torch", shipped=SHIPPED) -> list[dict]:
    """Per (proposer, scene) of `shipped`: network_ms and propose_ms (medians over frames x repeats) and their
    ratio."""
    rows = []
    for name, scene_id in shipped:
        observations = _frames(scene_id, frames)
        proposer = make_proposer(name, backend=backend)
        network, whole = [], []
        for obs in observations:
            x = network_input(fitted(obs.rgb, proposer.net.cfg.input_size))
            proposer.runner(x), proposer.propose(obs)  # warm-up
            for _ in range(repeats):
                t = time.perf_counter()
                proposer.runner(x)
                network.append(time.perf_counter() - t)
                t = time.perf_counter()
                proposer.propose(obs)
                whole.append(time.perf_counter() - t)
        network_ms, propose_ms = 1000 * float(np.median(network)), 1000 * float(np.median(whole))
        rows.append({"proposer": name, "scene": scene_id, "backend": backend, "network_ms": network_ms,
                     "propose_ms": propose_ms, "ratio": propose_ms / network_ms})
    return rows


def proposer_table(rows: list[dict]) -> str:
    head = ["proposer", "frames of", "network ms", "whole propose() ms", "propose / network"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += [f"| {r['proposer']} | {r['scene']} | {r['network_ms']:.1f} | {r['propose_ms']:.1f} | {r['ratio']:.2f} |"
              for r in rows]
    return "\n".join(lines)
