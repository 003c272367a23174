"""The fidelity table's rules: every verdict it can give, its figures from shipped rows, one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from binpick.experiments.cli import main
from binpick.experiments.fidelity import fidelity_table, measure, read_claims, verdict

ROOT = Path(__file__).parents[1]
BELT = "docs/results/s0-robustness/cells/conveyor-v0"


def _diff(value, lo, hi, **kw):
    return {"value": value, "ci95": [lo, hi], "difference": True, "unit_n": "trials", **kw}


def test_the_seeds_that_would_settle_a_difference_follow_the_t_test():
    from binpick.experiments.fidelity import _seeds_to_settle

    assert _seeds_to_settle(1.0) == 17  # two-sample t, 80% power: 17 a side for one standard deviation (tables)
    assert _seeds_to_settle(2.0) == 6 and _seeds_to_settle(0.5) == 64
    assert _seeds_to_settle(0.001, most=50) is None


def test_every_verdict_of_a_difference():
    up = {"paper_value": 0.10}
    assert verdict(up, _diff(0.08, 0.01, 0.12)) == "reproduced"  # the paper's side, its size within
    assert verdict(up, _diff(0.05, 0.01, 0.09)) == ("reproduced, smaller than the paper's (its size is outside the "
                                                    "interval)")
    assert verdict(up, _diff(0.2, 0.15, 0.25)).startswith("reproduced, larger than the paper's")
    assert verdict(up, _diff(-0.05, -0.09, -0.01)) == "not reproduced (the other way)"
    assert verdict(up, _diff(0.01, -0.03, 0.05)).startswith("not reproduced (the paper's size")
    assert verdict(up, _diff(0.04, -0.02, 0.12, settle=450)) == "inconclusive (about 450 trials would settle it)"
    # paired trials whose interval excludes 0 while McNemar's p does not decide: neither way
    undecided = verdict(up, _diff(0.08, 0.01, 0.12, p=0.125, settle=300))
    assert undecided == "inconclusive (about 300 trials would settle it)"
    assert verdict(up, _diff(-0.08, -0.12, -0.01, p=0.064)).startswith("not reproduced (the paper's size")
    assert verdict(up, _diff(0.08, 0.01, 0.12, p=0.01)) == "reproduced"
    assert verdict(up, _diff(0.004, -0.12, 0.13, unit_n="seeds", settle=None, settle_beyond=1000)) == (
        "inconclusive (more than 1000 seeds a side would be needed)")
    down = {"paper_value": -2.4, "better": "lower"}
    assert verdict(down, _diff(-1.0, -1.5, -0.5)).startswith("reproduced, smaller")
    assert verdict(down, _diff(-2.0, -2.6, -1.4)) == "reproduced"
    assert verdict({"better": "lower"}, _diff(0.2, 0.1, 0.3)) == "not reproduced (the other way)"  # no paper figure
    assert verdict(up, {"value": 0.05, "ci95": None, "difference": True}) == "no interval"
    assert verdict(up, {"value": None, "ci95": None}) == "not measured yet"


def test_every_verdict_of_a_value_and_a_bound():
    assert verdict({"paper_value": 0.95}, {"value": 0.90, "ci95": [0.85, 0.96]}) == "reproduced"  # reaches it
    assert verdict({"paper_value": 0.95}, {"value": 0.98, "ci95": [0.96, 0.99]}) == "reproduced"  # passes it
    assert verdict({"paper_value": 0.95}, {"value": 0.90, "ci95": [0.85, 0.93]}) == "not reproduced"
    assert verdict({"paper_value": 3.0, "better": "lower"}, {"value": 4.0, "ci95": [3.5, 4.5]}) == "not reproduced"
    assert verdict({}, {"value": 0.9, "ci95": [0.8, 0.95]}) == "no paper figure"
    below = {"paper_value": 1.0, "bound": "below"}
    assert verdict(below, {"value": 0.9, "ci95": [0.85, 0.95]}) == "reproduced"
    assert verdict(below, {"value": 1.1, "ci95": [1.05, 1.15]}) == "not reproduced"
    assert verdict(below, {"value": 1.0, "ci95": [0.95, 1.05]}) == "inconclusive"


def test_figures_come_from_the_shipped_rows(monkeypatch):
    monkeypatch.chdir(ROOT)
    same = measure({"run_a": f"{BELT}/yolov8-n/normal", "run_b": f"{BELT}/yolov8-n/normal", "metric": "jitter_px"})
    assert same["value"] == 0.0 and same["ci95"] == [0.0, 0.0] and same["n"] > 100  # a run against itself
    pair = measure({"run_a": f"{BELT}/soe-yolov8-n/normal", "run_b": f"{BELT}/oracle/normal"})
    assert pair["n"] == 200 and pair["ci95"][0] < pair["value"] < pair["ci95"][1]
    one = measure({"run": f"{BELT}/oracle/normal"})
    assert one["value"] == pytest.approx(0.98) and one["n"] == 200  # the sweep's table: 98.0 (95-99)
    exact = measure({"eval": "docs/results/readme/eval/bag-suction-bags-test60", "metric": "at_threshold.frames_exact",
                     "per_frame": True})
    assert exact["value"] == pytest.approx(8 / 60) and exact["ci95"][0] < 8 / 60 < exact["ci95"][1]


def test_figures_of_a_seed_study(monkeypatch):
    import json

    monkeypatch.chdir(ROOT)
    study = "docs/results/s0-seeds"
    seeds = json.loads((ROOT / study / "seeds.json").read_text())["variants"]["yolov8-n"]
    value = measure({"study": study, "variant": "yolov8-n", "test": "dense-test120", "metric": "ap_small"})
    assert value["value"] == pytest.approx(seeds["summary"]["dense-test120"]["ap_small"]["mean"])
    assert value["n"] == len(seeds["seeds"]) and value["ci95"][0] < value["value"] < value["ci95"][1]
    same = measure({"study": study, "a": "yolov8-n", "b": "yolov8-n", "test": "dense-test120", "metric": "ap_small"})
    assert same["value"] == 0.0 and same["ci95"][0] < 0 < same["ci95"][1]  # a detector against itself
    with pytest.raises(ValueError, match="has variants yolov8-n"):
        measure({"study": study, "variant": "yolov9", "test": "dense-test120"})
    with pytest.raises(ValueError, match="got 'yolov8-n' on 'bin-test'"):
        measure({"study": study, "variant": "yolov8-n", "test": "bin-test"})


def test_bad_claims_are_one_line_errors(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    cases = [('[[claim]]\nseed = "S0"\nclaim = "x"\npaper = "1"\nsource = { run = "a" }\ncolour = 1\n',
              "unknown key 'colour'"),
             ('[[claim]]\nseed = "S0"\nclaim = "x"\npaper = "1"\n', "missing 'source'"),
             ('[[claim]]\nseed = "S0"\nclaim = "x"\npaper = "1"\nsource = { runs = "a" }\n', "source needs study"),
             ('[[claim]]\nseed = "S0"\nclaim = "x"\npaper = "1"\nbetter = "up"\nsource = { run = "a" }\n',
              "better must be higher or lower"),
             ('title = "x"\n', "give \\[\\[claim\\]\\] tables only")]
    for text, message in cases:
        (tmp_path / "claims.toml").write_text(text)
        with pytest.raises(ValueError, match=message):
            read_claims(tmp_path)
    (tmp_path / "claims.toml").write_text('[[claim]]\nseed = "S0"\nclaim = "x"\npaper = "1"\n'
                                          'source = { run = "docs/results/nowhere" }\n')
    with pytest.raises(ValueError, match="docs/results/nowhere is not there; ship it first"):
        fidelity_table(tmp_path)
    assert main(["report", str(tmp_path), "--table", "fidelity"]) == 2
