import json

import cv2
import numpy as np
import pytest

from binpick.detector import dataset
from binpick.experiments.cli import main
from binpick.experiments.datagen import DatagenSpec, generate
from binpick.sim.catalog import CLASS_NAMES
from binpick.sim.config import SceneConfig

SPEC = DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=4, width=320, height=240), frames=6,
                   sequence_length=2, seed=3)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds") / "tiny"
    report = generate(SPEC, root, progress=False)
    return root, report


def test_sequences_stay_in_one_split_and_splits_follow_the_ratios(tiny):
    root, report = tiny
    splits = dataset.read_splits(root)
    assert sum(len(v) for v in splits.values()) == 6
    seq_split = {}
    for name, ids in splits.items():
        for fid in ids:
            assert seq_split.setdefault(fid.split("_")[0], name) == name
    assert [len(splits[s]) // 2 for s in ("train", "val", "test")] == [2, 0, 1]  # 3 sequences cut 7:1:2


def test_same_seed_same_dataset(tiny, tmp_path):
    root, _ = tiny
    again = tmp_path / "again"
    generate(SPEC, again, progress=False)
    for sub in ("rgb", "depth", "masks"):
        for p in sorted((root / sub).iterdir()):
            assert (again / sub / p.name).read_bytes() == p.read_bytes()
    assert (again / "coco" / "train.json").read_text() == (root / "coco" / "train.json").read_text()


def test_frame_round_trip(tiny):
    root, _ = tiny
    fid = dataset.split_ids(root, "train")[0]
    frame = dataset.load_frame(root, fid)
    rec = dataset.read_record(root, fid)
    assert frame.rgb.shape == (240, 320, 3) and frame.depth.dtype == np.float32
    assert len(frame.labels) == sum(lab["labeled"] for lab in rec["labels"])
    for lab in frame.labels:
        assert (frame.seg == lab.instance).sum() == lab.visible_px
        assert 0.6 < frame.depth[int(lab.center_uv[1]), int(lab.center_uv[0])] < 0.7


def test_coco_round_trip_masks_and_fields(tiny):
    from faster_coco_eval.core import mask as mask_utils

    root, _ = tiny
    coco = json.loads((root / "coco" / "train.json").read_text())
    assert [c["name"] for c in coco["categories"]] == list(CLASS_NAMES)  # global class ids, one list for every scene
    ann = coco["annotations"][0]
    image = next(im for im in coco["images"] if im["id"] == ann["image_id"])
    masks = cv2.imread(str(root / "masks" / f"{image['frame']}.png"), cv2.IMREAD_UNCHANGED).astype(int) - 1
    decoded = mask_utils.decode({"size": ann["segmentation"]["size"], "counts": ann["segmentation"]["counts"]})
    np.testing.assert_array_equal(decoded.astype(bool), masks == ann["instance"])
    assert ann["area"] == int(decoded.sum())
    x, y, w, h = ann["bbox"]
    ys, xs = np.nonzero(decoded)
    assert (x, y, x + w, y + h) == (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
    for key in ("rho", "small", "visibility", "occlusion", "grasp_center", "grasp_angle", "grasp_rects"):
        assert key in ann
    assert ann["small"] is (ann["rho"] < 0.01)


def test_yolo_and_cornell_round_trip(tiny):
    root, _ = tiny
    coco = json.loads((root / "coco" / "train.json").read_text())
    image = coco["images"][0]
    anns = [a for a in coco["annotations"] if a["image_id"] == image["id"]]
    rows = np.loadtxt(root / "yolo" / "labels" / "train" / f"{image['frame']}.txt", ndmin=2)
    assert len(rows) == len(anns)
    for row, a in zip(rows, anns, strict=True):
        x, y, w, h = a["bbox"]
        W, H = image["width"], image["height"]
        np.testing.assert_allclose(row, [a["category_id"] - 1, (x + w / 2) / W, (y + h / 2) / H, w / W, h / H],
                                   atol=1e-5)
    assert (root / "yolo" / "images" / "train" / f"{image['frame']}.png").exists()
    assert "names:" in (root / "yolo" / "data.yaml").read_text()
    rects = dataset.read_cornell(root / "cornell" / "train" / f"{image['frame']}cpos.txt")
    assert len(rects) == sum(len(a["grasp_rects"]) for a in anns)
    np.testing.assert_allclose(rects[0], np.array(anns[0]["grasp_rects"][0]), atol=0.01)


def test_resume_finishes_a_killed_run(tmp_path):
    root = tmp_path / "ds"
    generate(SPEC, root, progress=False)
    killed = sorted((root / "frames").iterdir())[-1]
    killed.unlink()  # the last frame's JSON was never written
    with pytest.raises(ValueError, match="--resume"):
        generate(SPEC, root, progress=False)
    report = generate(SPEC, root, resume=True, progress=False)
    assert report["written"] == 2 and killed.exists()


@pytest.mark.parametrize("setup, argv, needle", [
    (None, ["eval", "--data", "{missing}", "--out", "{out}"], "not a binpick dataset"),
    ("corrupt", ["eval", "--data", "{ds}", "--out", "{out}"], "corrupt"),
    ("copy", ["eval", "--data", "{ds}", "--split", "holdout", "--out", "{out}"], "valid: train, val, test"),
    ("mismatch", ["eval", "--data", "{ds}", "--split", "train", "--out", "{out}"], "is 100x100"),
    ("copy", ["stats", "{missing}"], "not a binpick dataset"),
    ("copy", ["datagen", "--out", "{ds}", "--frames", "2"], "another config"),
    (None, ["datagen", "--out", "{ds}", "--splits", "7:1"], "three non-negative"),
    (None, ["datagen", "--out", "{ds}", "--split-mode", "random"], "valid: sequence, object"),
])
def test_bad_datasets_exit_2_with_one_line(tiny, tmp_path, capsys, setup, argv, needle):
    import shutil

    root, _ = tiny
    ds = tmp_path / "ds"
    if setup:
        shutil.copytree(root, ds)
    if setup == "corrupt":
        (ds / "config.json").write_text("{not json")
    if setup == "mismatch":
        fid = dataset.split_ids(ds, "train")[0]
        cv2.imwrite(str(ds / "rgb" / f"{fid}.png"), np.zeros((100, 100, 3), np.uint8))
    before = {p: p.read_bytes() for p in ds.rglob("*") if p.is_file()} if setup else {}
    args = [a.format(missing=tmp_path / "nothing", ds=ds, out=tmp_path / "out") for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert {p: p.read_bytes() for p in before} == before


def test_eval_writes_the_metrics_keys_and_plots(tiny, tmp_path):
    from binpick.experiments.eval_run import evaluate

    root, _ = tiny
    m = evaluate("oracle", root, "train", tmp_path / "ev")
    for key in ("map50", "map50_95", "ap_small", "ap_rho_small", "recall_small", "center_error_px", "latency_ms",
                "cornell_accuracy"):
        assert key in m
    assert m["map50"] == pytest.approx(1.0) and m["cornell_accuracy"] == 1.0 and m["center_error_px"] < 1e-6
    saved = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert saved["map50_95"] == pytest.approx(m["map50_95"])
    for png in ("pr_curve.png", "ap_by_size.png"):
        assert (tmp_path / "ev" / png).stat().st_size > 1000


def test_stats_and_report(tiny, tmp_path):
    from binpick.experiments.report import write_report
    from binpick.experiments.stats import write_stats

    root, _ = tiny
    s = write_stats(root, tmp_path / "st")
    assert s["objects"] == sum(len(json.loads((root / "coco" / f"{x}.json").read_text())["annotations"])
                               for x in ("train", "val", "test"))
    assert (tmp_path / "st" / "dataset_stats.png").stat().st_size > 1000
    from binpick.experiments.eval_run import evaluate

    m = evaluate("classical", root, "train", tmp_path / "ev")
    by_type = m["center_error_px_by_type"]  # the centre error split by the matched part's type adds up to the whole
    matched = sum(e["matched"] for e in by_type.values())
    types = {lab.type_name for fid in dataset.split_ids(root, "train") for lab in dataset.load_frame(root, fid).labels}
    assert matched and set(by_type) <= types
    assert sum(e["mean"] * e["matched"] for e in by_type.values()) / matched == pytest.approx(m["center_error_px"])
    assert "| part type | matched proposals |" in (tmp_path / "ev" / "metrics.md").read_text()
    text = write_report([tmp_path / "ev"], tmp_path / "rep")
    assert "classical" in text and (tmp_path / "rep" / "pareto.png").exists()
    with pytest.raises(ValueError, match="holds no trial run"):
        write_report([tmp_path / "st"], tmp_path / "rep2")


def test_a_detector_with_nothing_above_its_threshold_still_has_its_ap(tiny, tmp_path):
    """mAP is computed over every box above 0.001, not only the proposals: a threshold nothing clears gives
    AP from those boxes and an empty operating point, not "no detection metrics"."""
    from binpick.experiments.eval_run import evaluate

    root, _ = tiny
    m = evaluate("yolov8-n", root, "train", tmp_path / "ev", {"conf": 0.9999})
    assert m["detections_at_threshold"] == 0 and m["detections"] > 0
    assert isinstance(m["map50"], float) and m["at_threshold"]["boxes"] == 0


def test_no_test_scene_of_one_dataset_is_a_training_scene_of_another():
    """Seed streams name their split: the same --seed with other sizes and ratios shares test scenes with
    other test splits at most, never with a training split."""
    a = DatagenSpec(scene="bin-v0", scene_config=SceneConfig(), frames=40, seed=0)
    b = DatagenSpec(scene="bin-v0", scene_config=SceneConfig(), frames=25, seed=0, split_ratios=(1, 1, 3))
    by_split = {}
    for spec in (a, b):
        for s, split in enumerate(spec.sequence_splits()):
            by_split.setdefault(split, set()).add(spec.scene_seed(s))
    assert by_split["train"] and by_split["test"] and not by_split["train"] & (by_split["test"] | by_split["val"])
    from binpick.experiments.trials import TrialSpec

    run = TrialSpec(scene="bin-v0", scene_config=SceneConfig(), proposer="oracle", seed=0)
    trials = {run.trial_seed(i) for i in range(200)}
    assert not trials & by_split["train"]


def test_a_scene_that_blows_up_is_drawn_again_and_said_so(tmp_path, capsys):
    """fault.settle_blowup (tests only) blows up settling for a seeded share of scenes: datagen draws each
    such scene again from its split's stream, with a warning line, and records the redraw."""
    from binpick.sim.config import FaultConfig
    from binpick.sim.errors import SimulationInvalid

    cfg = SceneConfig(parts=2, width=160, height=120, fault=FaultConfig(settle_blowup=0.5))
    generate(DatagenSpec(scene="bin-v0", scene_config=cfg, frames=6, seed=5), tmp_path / "d", progress=False)
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning: sequence")]
    recs = [dataset.read_record(tmp_path / "d", f.stem) for f in sorted((tmp_path / "d" / "frames").glob("*.json"))]
    assert len(recs) == 6 and warnings and all("drawn again" in w for w in warnings)
    assert sum(r["seed_stream"]["redraw"] for r in recs) == len(warnings)
    always = SceneConfig(parts=2, width=160, height=120, fault=FaultConfig(settle_blowup=1.0))
    with pytest.raises(SimulationInvalid, match="in 4 scene draws"):
        generate(DatagenSpec(scene="bin-v0", scene_config=always, frames=1, seed=5), tmp_path / "e", progress=False)


@pytest.mark.parametrize("scene", ["bin-v0", "bags-v0", "household-v0", "heap-mixed-v0"])
def test_datagen_makes_the_recorded_frames(scene):
    """Speed-ups keep the dataset: the frames of tests/golden/frames.json (tests/golden/record_frames.py), image
    for image and record for record (by the rules of tests/golden/compare.py: floats within rounding)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from golden.compare import differing, image_differences
    from golden.record_frames import DATASETS, GOLDEN_FRAMES, frame_summaries

    want = json.loads(GOLDEN_FRAMES.read_text())[scene]
    _, frames, options = next(d for d in DATASETS if d[0] == scene)
    got = json.loads(json.dumps(frame_summaries(scene, frames, options)))  # as it reads back from the file
    assert sorted(got) == sorted(want)
    for fid, recorded in want.items():
        changed = image_differences(recorded["images"], got[fid]["images"]) + differing(
            {k: recorded[k] for k in ("shapes", "record")}, {k: got[fid][k] for k in ("shapes", "record")})
        assert not changed, f"{scene} frame {fid}: {', '.join(changed)} differ from the recorded frame"
