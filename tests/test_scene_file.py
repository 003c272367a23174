"""Scene files: every registered scene printed as a file and read back is the same scene (same config, same
layout for the same seed); a file runs like an id, and only the keys it names change its base."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from binpick.experiments.cli import main
from binpick.sim.cells import make_workcell
from binpick.sim.config import SCENES, SceneConfig
from binpick.sim.layout import sample_layout
from binpick.sim.scene_file import parse_scene, to_toml


def _layout(config: SceneConfig, seed: int) -> list:
    return [(t.name, xy.tolist(), yaw, z) for t, xy, yaw, z in
            sample_layout(config, make_workcell(config), np.random.default_rng(seed))]


@pytest.mark.parametrize("scene_id", list(SCENES))
def test_every_registered_scene_round_trips(scene_id, tmp_path, capsys):
    assert main(["scene", "show", scene_id]) == 0
    text = capsys.readouterr().out
    path = tmp_path / "copy.toml"
    path.write_text(text)
    read_id, config = parse_scene(path.read_text(), str(path))
    assert (read_id, config) == (scene_id, SCENES[scene_id])
    assert to_toml(read_id, config) == text
    for seed in (0, 7):
        assert _layout(config, seed) == _layout(SCENES[scene_id], seed)


def test_a_file_changes_only_what_it_names():
    scene_id, config = parse_scene('base = "bin-dense-v0"\nparts = 6\n[sensor]\nblur_px = 3\n', "t.toml",
                                   default_id="small-dense")
    base = SCENES["bin-dense-v0"]
    assert scene_id == "small-dense"
    assert config == base.replace(parts=6, sensor=dataclasses.replace(base.sensor, blur_px=3))
    assert parse_scene('sensor = "ideal"\n', "t.toml")[1].sensor.model == "ideal"
    assert parse_scene("", "t.toml") == ("scene", SceneConfig())


def test_a_scene_file_runs_as_its_id_and_the_same_as_the_registered_scene(tmp_path, capsys):
    main(["scene", "show", "bin-v0", "--set", "parts=4"])
    path = tmp_path / "four.toml"
    path.write_text(capsys.readouterr().out.replace('id = "bin-v0"', 'id = "four-parts"'))
    for scene, out in ((str(path), "file"), ("bin-v0", "id")):
        argv = ["trials", "--scene", scene, "--trials", "2", "--no-progress", "--out", str(tmp_path / out)]
        assert main(argv + (["--set", "parts=4"] if out == "id" else [])) == 0
    rows = {out: [json.loads(x) for x in (tmp_path / out / "attempts.jsonl").read_text().splitlines()]
            for out in ("file", "id")}
    assert {r["scene"] for r in rows["file"]} == {"four-parts"}
    strip = ("scene", "wall_s", "detect_s", "phase_s")
    assert [{k: v for k, v in r.items() if k not in strip} for r in rows["file"]] == \
           [{k: v for k, v in r.items() if k not in strip} for r in rows["id"]]
