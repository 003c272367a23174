"""`binpick seeds`: every variant trained with every seed and evaluated, intervals over seeds, comparisons,
resume, and one-line errors for bad specs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from binpick.experiments.cli import main
from binpick.experiments.seed_study import run_study
from binpick.experiments.seed_study_results import METRICS, _metric, mean_interval, welch_difference
from binpick.experiments.seed_study_spec import SeedStudySpec, Variant, read_spec
from binpick.experiments.seed_study_tables import headline_metric, measured_metrics, seeds_readme_table

SPEC = """
data = ["{data}"]
tests = ["{test}"]
seeds = [0, 1]
compare = [["yolov8-p2-n", "yolov8-n"]]
[recipe]
epochs = 1
iters = 2
batch = 2
imgsz = 64
val_frames = 1
[[variant]]
name = "yolov8-n"
[[variant]]
name = "yolov8-p2-n"
"""


def test_mean_interval_and_welch_match_the_textbook():
    s = mean_interval([1.0, 2.0, 3.0])
    half = stats.t.ppf(0.975, 2) * 1.0 / np.sqrt(3)  # sd 1
    assert s["mean"] == 2.0 and s["sd"] == 1.0 and np.allclose(s["ci95"], [2 - half, 2 + half])
    assert mean_interval([0.5])["ci95"] is None
    near_one = mean_interval([0.857, 0.898])  # two seeds' recall: t(0.975, 1) = 12.7 reaches past 1
    assert near_one["ci95"][1] > 1 and mean_interval([0.857, 0.898], (0.0, 1.0))["ci95"] == [near_one["ci95"][0], 1.0]
    a, b = [0.90, 0.92, 0.91], [0.80, 0.86, 0.83]
    d = welch_difference(a, b)
    assert np.isclose(d["p"], stats.ttest_ind(a, b, equal_var=False).pvalue)
    assert d["ci95"][0] > 0 and d["verdict"] == "A better"
    assert welch_difference(b, a)["verdict"] == "B better"
    assert welch_difference(a, b, lower_is_better=True)["verdict"] == "B better"  # an error: lower is better
    assert welch_difference([0.9, 0.8, 0.85], [0.86, 0.84, 0.85])["verdict"] == "inconclusive"
    assert welch_difference([0.9], [0.8, 0.7])["verdict"] == "inconclusive"  # one seed: no interval


def test_a_metric_the_test_set_cannot_give_is_none_and_the_headline_falls_back_to_map50():
    metrics = {"ap_small": float("nan"), "map50": 0.9, "at_threshold": {"f1": 0.8}}  # no part under 32 x 32 px
    assert _metric(metrics, "ap_small") is None and _metric(metrics, "at_threshold.f1") == 0.8
    assert _metric(metrics, "at_threshold.recall") is None  # an evaluation from before the key
    assert mean_interval([None, None]) is None

    def summary(ap_small):
        return {"variants": {"a": {"summary": {"t": {k: mean_interval([0.5, 0.6]) for k in METRICS} | {
            "ap_small": ap_small}}}, "b": {"summary": {}}}}

    assert "ap_small" not in measured_metrics(summary(None)) and "at_threshold.f1" in measured_metrics(summary(None))

    assert headline_metric(summary(None)) == "map50"
    assert headline_metric(summary(mean_interval([0.5, 0.6]))) == "ap_small"


def test_bad_specs_are_one_line_errors(tmp_path):
    ok = {"data": ("d",), "tests": ("t",), "seeds": (0, 1), "variants": (Variant("yolov8-n", "yolov8-n"),)}
    for change, message in [({"seeds": (0, 0)}, "different integers"),
                            ({"seeds": ()}, "seeds: give at least one"),
                            ({"recipe": {"lr": 1}}, "unknown option 'lr'; valid: epochs"),
                            ({"compare": (("yolov8-n", "soe"),)}, "must name two of the variants"),
                            ({"variants": (Variant("x", "yolov8-n", {"fusion": False}),)}, "variant 'x'"),
                            ({"tests": ("a/t", "b/t")}, "test set folder 't' given twice"),
                            ({"variants": (Variant("c", "csam-yolov8-n"),)}, "unknown proposer 'csam-yolov8-n'")]:
        with pytest.raises(ValueError, match=message):
            SeedStudySpec(**{**ok, **change})
    path = tmp_path / "s.toml"
    path.write_text('data = ["d"]\ntests = ["t"]\n[[variant]]\nname = "yolov8-n"\nsoe = 3\n')
    with pytest.raises(ValueError, match="variant 1: give name"):
        read_spec(path)
    assert main(["seeds", str(path), "--out", str(tmp_path / "out")]) == 2


def test_every_shipped_spec_reads_and_builds_its_training_configs(tmp_path):
    from binpick.experiments.seed_study_spec import STUDIES

    names = sorted(p.stem for p in STUDIES.glob("*.toml"))
    assert {"s0-seeds", "s3-c922", "s0-lambda3-seeds"} <= set(names)
    for name in names:
        spec = read_spec(STUDIES / f"{name}.toml")
        configs = [spec.train_config(v, seed, tmp_path) for v in spec.variants for seed in spec.seeds]
        assert len({c.out for c in configs}) == len(configs), name  # every run a folder of its own
    lambdas = {v.name: v.soe.get("lambda_grasp", 1.0) for v in read_spec(STUDIES / "s0-lambda3-seeds.toml").variants}
    assert sorted(lambdas.values()) == [1.0, 3.0, 10.0]


def test_study_trains_every_seed_evaluates_and_resumes(tmp_path):
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.sim.config import SceneConfig

    small = SceneConfig(parts=3, width=128, height=96)
    generate(DatagenSpec(scene="bin-v0", scene_config=small, frames=8, seed=1), tmp_path / "data", progress=False)
    generate(DatagenSpec(scene="bin-v0", scene_config=small, frames=2, seed=1, split_ratios=(0, 0, 1)),
             tmp_path / "test", progress=False)
    path = tmp_path / "study.toml"
    path.write_text(SPEC.format(data=tmp_path / "data", test=tmp_path / "test"))
    spec, out = read_spec(path), tmp_path / "study"
    summary = run_study(spec, out, progress=False)
    for name in ("yolov8-n", "yolov8-p2-n"):
        v = summary["variants"][name]
        assert sorted(v["seeds"]) == [0, 1]
        assert v["best_seed"] == max(v["seeds"], key=lambda s: v["seeds"][s]["training"]["val_fitness"])
        for metric in ("map50", "map50_95", "ap_small", "center_error_px"):  # a 1-epoch network may give None
            values = [x for x in (v["seeds"][s]["tests"]["test"][metric] for s in (0, 1)) if x is not None]
            got = v["summary"]["test"][metric]
            assert (got is None) if not values else np.isclose(got["mean"], np.mean(values))
            if got and got["ci95"]:  # near 0 at one epoch: two seeds' t interval reaches below what it can be
                assert got["ci95"][0] >= 0 and (metric == "center_error_px" or got["ci95"][1] <= 1)
        recorded = json.loads((out / "eval" / name / "seed1" / "test" / "metrics.json").read_text())
        assert recorded["proposer_recipe"].startswith("1 epochs")  # the eval ran the study's own weights
    assert [c["test"] for c in summary["comparisons"]] == ["test"]
    text = (out / "seeds.md").read_text()
    assert "## AP_small" in text and "yolov8-p2-n" in text and "(best)" in text
    assert (out / "seeds.png").stat().st_size > 0
    with pytest.raises(ValueError, match="--resume"):
        run_study(spec, out, progress=False)
    first = json.loads((out / "seeds.json").read_text())
    assert main(["report", str(out), "--ship", str(tmp_path / "shipped")]) == 0  # its record, without weights
    shipped = tmp_path / "shipped" / "study"
    assert not list(shipped.rglob("*.pt")) and (shipped / "train" / "yolov8-n" / "seed1" / "log.csv").is_file()
    assert seeds_readme_table(shipped) == seeds_readme_table(out)  # the README's view, from the record alone
    assert main(["report", str(shipped), "--table", "seeds"]) == 0
    (out / "eval" / "yolov8-n" / "seed0" / "test" / "metrics.json").unlink()  # a study killed before this eval
    run_study(spec, out, resume=True, progress=False)
    assert json.loads((out / "seeds.json").read_text()) == first  # the same weights, the same figures
