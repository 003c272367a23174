"""Refactors keep behaviour: trials rerun now give the rows recorded in tests/golden/rows.jsonl.gz (made by
tests/golden/record.py before issue 16's changes, recorded again for issue 18's timing of an attempt), field by
field, timings aside: discrete fields exactly, floats within rounding (tests/golden/compare.py; other CPUs
round differently in the last digits)."""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))

from golden.compare import differing  # noqa: E402
from golden.record import GOLDEN, RUNS, golden_spec  # noqa: E402

from binpick.controllers.judge import TrialRow  # noqa: E402
from binpick.experiments.trials import TrialRunner  # noqa: E402

torch.set_num_threads(1)  # as the rows were recorded (and as workers run): oneDNN's sums depend on the threads
ROWS = [json.loads(line) for line in gzip.decompress(GOLDEN.read_bytes()).decode().splitlines()]
FAST = 2  # trials per run in CI; all of them with -m slow


def _recorded(scene: str, proposer: str) -> list[dict]:
    return [r for r in ROWS if r["scene"] == scene and r["proposer"] == proposer]


def _check(scene: str, proposer: str, n: int) -> None:
    runner = TrialRunner(golden_spec(scene, proposer))
    try:
        for want in _recorded(scene, proposer)[:n]:
            got = json.loads(json.dumps(TrialRow.comparable(runner.run(want["trial"]))))
            changed = differing(want, got)
            assert not changed, f"{scene} / {proposer} trial {want['trial']} differs in {', '.join(changed)}"
    finally:
        runner.close()


def test_golden_rows_were_recorded_for_every_run():
    assert [(s, p, len(_recorded(s, p))) for s, p, _ in RUNS] == [(s, p, n) for s, p, n in RUNS]


@pytest.mark.parametrize("scene, proposer, n", [(s, p, 1 if p != "oracle" else FAST) for s, p, _ in RUNS])
def test_the_first_trials_give_the_golden_rows(scene, proposer, n):
    _check(scene, proposer, n)


@pytest.mark.slow
@pytest.mark.parametrize("scene, proposer, n", RUNS)
def test_every_golden_row(scene, proposer, n):
    _check(scene, proposer, n)


def test_the_comparison_tells_rounding_from_a_change():
    """Other CPUs' last digits pass; a value moved beyond rounding, a discrete one changed, or a frame's images
    changed beyond a part's edge fail."""
    import numpy as np
    from golden.compare import image_differences, image_summary

    row = {"outcome": "SUCCESS", "trial": 3, "grip_width_m": 0.0123456789, "candidate": {"u": 310.25, "box": [1, 2]},
           "labels": [{"visible_px": 400, "visibility": 0.8, "box": [10, 20, 30, 40]}]}
    moved = json.loads(json.dumps(row))
    assert differing(row, moved) == []
    moved["grip_width_m"] *= 1 + 4e-8  # what another CPU gave
    moved["labels"][0].update(visible_px=402, visibility=0.804, box=[11, 20, 30, 39])  # an edge's pixels
    assert differing(row, moved) == []
    changes = ((("grip_width_m",), 0.0124), (("outcome",), "MISSED"), (("trial",), 4), (("candidate", "u"), 311.0),
               (("labels", 0, "visible_px"), 300), (("labels", 0, "box"), [10, 20, 36, 40]))
    for path, value in changes:
        changed = json.loads(json.dumps(row))
        target = changed
        for k in path[:-1]:
            target = target[k]
        target[path[-1]] = value
        assert differing(row, changed), path
    rng = np.random.default_rng(0)
    rgb, depth = rng.integers(0, 256, (480, 640, 3), np.uint8), rng.integers(600, 700, (480, 640)).astype(np.uint16)
    masks = np.zeros((480, 640), np.uint16)
    masks[100:200, 100:300] = 1
    base = json.loads(json.dumps(image_summary(rgb, depth, masks)))
    edge = masks.copy()
    edge[200, 100:102] = 1  # two pixels more at a part's edge
    assert image_differences(base, image_summary(rgb, depth, edge)) == []
    shifted = np.zeros_like(masks)
    shifted[100:200, 300:500] = 1
    brighter, nearer, lost = np.clip(rgb.astype(int) + 40, 0, 255).astype(np.uint8), depth - 5, depth.copy()
    lost[:240] = 0
    assert image_differences(base, image_summary(brighter, depth, masks)) == ["rgb"]
    assert image_differences(base, image_summary(rgb, nearer, masks)) == ["depth"]
    assert "depth_lost" in image_differences(base, image_summary(rgb, lost, masks))
    assert image_differences(base, image_summary(rgb, depth, np.where(masks > 0, 0, masks))) == ["masks"]
    assert image_differences(base, image_summary(rgb, depth, shifted)) == ["masks"]  # as many pixels, elsewhere
