"""binpick suite and leaderboard: the shipped v1 protocol reads and its seed lists hold; a suite run per
proposer records the suite's hash; the leaderboard ranks runs of one suite and refuses mixed ones."""

from __future__ import annotations

import json

import numpy as np
import pytest

from binpick.experiments.cli import main
from binpick.experiments.suite import read_suite, suite_path
from binpick.sim.config import SCENES
from binpick.sim.errors import ConfigError


def _suite_file(path, scenes: dict, trials: int, version: str = "tiny", tamper: bool = False):
    text = f'schema = 1\nversion = "{version}"\ntrials = {trials}\n'
    for scene, seed in scenes.items():
        seeds = [int(np.random.SeedSequence([seed, i]).generate_state(1)[0]) for i in range(trials)]
        if tamper:
            seeds[0] += 1
        text += f'[scenes."{scene}"]\nseed = {seed}\ntrial_seeds = {seeds}\n'
    path.write_text(text)
    return path


V1_SCENES = ["bin-v0", "bin-dense-v0", "conveyor-v0", "bits-v0", "fixture-v0", "household-v0", "bags-v0"]


def test_the_v1_suite_covers_the_scenes_of_its_day_with_its_published_seeds():
    """v1 is fixed: the scenes registered when it was published (the heaps came later; a v2 would add them)."""
    suite = read_suite(suite_path("v1"))
    assert list(suite.scenes) == V1_SCENES and suite.trials == 100 and set(V1_SCENES) < set(SCENES)
    assert all(len(seeds) == 100 for _, seeds in suite.scenes.values())
    with pytest.raises(ConfigError, match="valid: v1"):
        suite_path("v0")


def test_a_suite_file_whose_seeds_do_not_follow_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="not those its run seed 5 gives"):
        read_suite(_suite_file(tmp_path / "bad.toml", {"bin-v0": 5}, 2, tamper=True))


def test_suite_runs_and_their_leaderboard(tmp_path, capsys):
    tiny = _suite_file(tmp_path / "tiny.toml", {"bin-v0": 5, "fixture-v0": 6}, 2)
    for proposer in ("oracle", "classical"):
        assert main(["suite", "--proposer", proposer, "--suite-file", str(tiny), "--no-progress",
                     "--out", str(tmp_path / proposer)]) == 0
    record = json.loads((tmp_path / "oracle" / "suite.json").read_text())
    assert record["schema_version"] == 1 and record["suite"] == "tiny" and len(record["suite_sha256"]) == 64
    assert set(record["scenes"]) == {"bin-v0", "fixture-v0"}
    assert all(s["trials"] == 2 for s in record["scenes"].values())
    capsys.readouterr()
    assert main(["leaderboard", str(tmp_path / "oracle"), str(tmp_path / "classical"),
                 "--out", str(tmp_path / "board")]) == 0
    board = json.loads((tmp_path / "board" / "leaderboard.json").read_text())
    assert [r["proposer"] for r in board["rows"]][0] in ("oracle", "classical")
    assert board["rows"][0]["success"] >= board["rows"][1]["success"] and board["rows"][0]["rank"] == 1
    assert all(r["trials"] == 4 for r in board["rows"])
    assert "| rank | proposer |" in (tmp_path / "board" / "leaderboard.md").read_text()
    assert (tmp_path / "board" / "leaderboard.png").stat().st_size > 5_000
    other = _suite_file(tmp_path / "other.toml", {"bin-v0": 5}, 1, version="other")
    assert main(["suite", "--suite-file", str(other), "--no-progress", "--out", str(tmp_path / "o2")]) == 0
    assert main(["leaderboard", str(tmp_path / "oracle"), str(tmp_path / "o2"), "--out", str(tmp_path / "b2")]) == 2
    assert "different suites" in capsys.readouterr().err
