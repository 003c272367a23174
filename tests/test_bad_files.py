"""Damaged and foreign files binpick reads: one line naming the file and what to do, exit 2, no traceback."""

from __future__ import annotations

import json
import shutil

import pytest
import torch

from experiments.cli import main
from experiments.datagen import DatagenSpec, generate
from sim.config import SceneConfig


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad") / "d"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=2, width=160, height=120), frames=10, seed=2),
             root, progress=False)
    return root


def _copy(data, tmp_path):
    out = tmp_path / "d"
    shutil.copytree(data, out)
    return out


def _coco_empty(d, tmp_path):
    (d / "coco" / "test.json").write_text("{}")
    return ["eval", "--proposer", "classical", "--data", str(d), "--split", "test", "--out", str(tmp_path / "e")]


def _frame_without_labels(d, tmp_path):
    f = sorted((d / "frames").glob("*.json"))[0]
    rec = json.loads(f.read_text())
    rec.pop("labels")
    f.write_text(json.dumps(rec))
    return ["stats", str(d)]


def _frame_truncated(d, tmp_path):
    f = sorted((d / "frames").glob("*.json"))[0]
    f.write_text(f.read_text()[:40])
    return ["stats", str(d)]


def _row_without_trial(d, tmp_path):
    out = tmp_path / "run"
    assert main(["trials", "--trials", "1", "--set", "parts=2", "--out", str(out), "--no-progress"]) == 0
    with open(out / "attempts.jsonl", "a") as f:
        f.write('{"x": 1}\n')
    return ["trials", "--trials", "2", "--set", "parts=2", "--out", str(out), "--resume", "--no-progress"]


def _summary_empty(d, tmp_path):
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "summary.json").write_text("{}")
    return ["report", str(tmp_path / "s"), "--out", str(tmp_path / "rep")]


def _weights_without_config(d, tmp_path):
    torch.save({"format": "binpick-yolo-1", "state_dict": {}}, tmp_path / "w.pt")
    return ["trials", "--proposer", "yolov8-n", "--proposer-set", f"weights={tmp_path / 'w.pt'}"]


def _weights_nan(d, tmp_path):
    blob = torch.load("detector/weights/yolov8-n.pt", weights_only=True)
    key = next(k for k, v in blob["state_dict"].items() if v.is_floating_point())
    blob["state_dict"][key] = torch.full_like(blob["state_dict"][key], float("nan"))
    torch.save(blob, tmp_path / "nan.pt")
    return ["trials", "--proposer", "yolov8-n", "--proposer-set", f"weights={tmp_path / 'nan.pt'}"]


def _weights_without_variant(d, tmp_path):
    blob = torch.load("detector/weights/yolov8-n.pt", weights_only=True)
    blob["config"] = {k: v for k, v in blob["config"].items() if k != "variant"}
    torch.save(blob, tmp_path / "novariant.pt")
    return ["trials", "--proposer", "yolov8-n", "--proposer-set", f"weights={tmp_path / 'novariant.pt'}"]


def _checkpoint_corrupt(d, tmp_path):
    out = tmp_path / "t"
    args = ["train", "--model", "yolov8-n", "--data", str(d), "--out", str(out), "--epochs", "1", "--iters", "1",
            "--batch", "2", "--imgsz", "64", "--val-frames", "1"]
    assert main(args) == 0
    (out / "last.pt").write_bytes(b"garbage")
    return [*args[:8], "2", *args[9:], "--resume"]


CASES = {"coco {}": (_coco_empty, "is not a COCO file"), "frame without labels": (_frame_without_labels, "no labels"),
         "truncated frame": (_frame_truncated, "is corrupt"), "row without trial": (_row_without_trial, "line 2"),
         "summary {}": (_summary_empty, "is not a trial summary"),
         "weights without config": (_weights_without_config, "w.pt"),
         "weights of NaN": (_weights_nan, "non-finite weights"),
         "weights without a variant": (_weights_without_variant, "names no variant"),
         "corrupt checkpoint": (_checkpoint_corrupt, "last.pt is not a readable binpick checkpoint")}


@pytest.mark.parametrize("case", CASES)
def test_damaged_file_is_one_line_naming_it(case, data, tmp_path, capsys):
    make, needle = CASES[case]
    argv = make(_copy(data, tmp_path), tmp_path)
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err, err
