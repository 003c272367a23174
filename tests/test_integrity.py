"""Proposers see what a real cell's sensors give and nothing else: the leak tests."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import binpick  # noqa: F401  (registers the gym ids)
from binpick.controllers.start_pose import make_scene
from binpick.detector.proposer import PROPOSERS, is_privileged, make_proposer, propose
from binpick.experiments.trials import TrialRunner, TrialSpec
from binpick.sim.config import SceneConfig, scene_config
from binpick.sim.errors import TruthAccessError
from binpick.sim.observation import Observation, capture

HOME = {"csam-yolo": "bits-v0", "yolox-shrink": "household-v0", "yolox": "household-v0", "bag-suction": "bags-v0"}
SENSOR_ONLY = [name for name in PROPOSERS if not is_privileged(make_proposer(name))]


def _key(c) -> tuple:
    return (c.u, c.v, c.angle, c.width_px, c.score, c.class_id, c.box, c.instance)


def test_only_the_oracle_is_privileged_and_no_option_makes_another():
    assert [name for name in PROPOSERS if name not in SENSOR_ONLY] == ["oracle"]
    with pytest.raises(ValueError, match="only the oracle receives ground truth"):
        make_proposer("classical", privileged=True)
    assert not {"seg", "labels", "scene"} & {f.name for f in dataclasses.fields(Observation)}


@pytest.mark.parametrize("name", SENSOR_ONLY)
def test_sealed_truth_leaves_every_sensor_only_proposer_unchanged(name):
    """The scene sealed (any access raises) gives the very candidates the proposer gives unsealed."""
    scene = make_scene(scene_config(HOME.get(name, "bin-v0")))
    try:
        scene.reset(0)
        obs, truth, _ = capture(scene)
        p = make_proposer(name)
        p.reset(0)
        free = p.propose(obs)
        p.reset(0)
        sealed = propose(p, obs, truth)
    finally:
        scene.close()
    assert [_key(c) for c in sealed] == [_key(c) for c in free]
    assert all(c.instance is None for c in sealed)


class _Peeker:
    """A proposer that got hold of the scene some other way and reads its parts."""

    name = "peeker"

    def __init__(self, scene) -> None:
        self.scene = scene

    def reset(self, seed: int) -> None:
        pass

    def propose(self, observation):
        return self.scene.parts


def test_reaching_for_the_scene_names_the_proposer_and_what_it_touched():
    scene = make_scene(SceneConfig(parts=2, width=160, height=120))
    try:
        scene.reset(0)
        obs, truth, _ = capture(scene)
        with pytest.raises(TruthAccessError, match="'peeker' touched the scene's 'parts'"):
            propose(_Peeker(scene), obs, truth)
        assert len(scene.parts) == 2  # unsealed again afterwards
    finally:
        scene.close()


def test_closed_loop_trials_run_sealed():
    spec = TrialSpec(scene="bin-v0", scene_config=SceneConfig(parts=4), proposer="classical", seed=0)
    runner = TrialRunner(spec)
    try:
        row = runner.run(0)
    finally:
        runner.close()
    assert row["n_candidates"] > 0 and row["outcome"] and row["sensor"] == "structured-light"


class _Spy:
    """Records what eval hands a proposer."""

    name = "spy"
    seen: list = []

    def reset(self, seed: int) -> None:
        pass

    def propose(self, *args):
        _Spy.seen.append(args)
        return []


def test_eval_hands_proposers_observations_only(tmp_path, monkeypatch):
    from binpick.experiments.datagen import DatagenSpec, generate
    from binpick.experiments.eval_run import evaluate

    root = tmp_path / "ds"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=3, width=160, height=120), frames=4,
                         sequence_length=1, seed=1, split_ratios=(0, 0, 1)), root, progress=False)
    monkeypatch.setitem(PROPOSERS, "spy", _Spy)
    evaluate("spy", root, "test", tmp_path / "eval")
    assert len(_Spy.seen) == 4 and all(len(a) == 1 and type(a[0]) is Observation for a in _Spy.seen)


# ---- the Gymnasium env ---------------------------------------------------------------------------
def test_gym_observation_holds_no_truth_unless_privileged():
    env = gym.make("binpick/Bin-v0", parts=2, width=160, height=120)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"rgb", "depth", "K", "T_world_camera"}
    env.close()


def test_wrong_class_on_the_belt_fails_placement():
    """The action names a class; a sorting cell puts the part in that class's bin, never its true one."""
    from binpick.detector.oracle import OracleProposer
    from binpick.sim.catalog import CLASS_NAMES

    outcomes = {}
    for wrong in (False, True):
        env = gym.make("binpick/Conveyor-v0", parts=1, belt_speed=0.0,
                       part_types=("screw_M4x16", "washer_M8", "pin_4x20", "ring_terminal_M4"), max_attempts=1)
        env.reset(seed=3)
        scene = env.unwrapped.scene
        obs, truth = env.unwrapped._captured
        oracle = OracleProposer()
        oracle.reset(0)
        best = oracle.propose(obs, truth)[0]
        true_class = CLASS_NAMES[best.class_id]
        other = next(c for c in scene.cell.bins if c != true_class)
        class_id = CLASS_NAMES.index(other) if wrong else best.class_id
        _, reward, _, _, info = env.step(np.array([best.u, best.v, best.angle, best.width_px, class_id], np.float32))
        outcomes[wrong] = (reward, info["outcome"])
        env.close()
    assert outcomes == {False: (1.0, "SUCCESS"), True: (0.0, "PLACE_FAIL")}


def test_readme_gym_snippet_runs_as_written(tmp_path):
    """The README's snippet, with its placeholders given values, in a fresh interpreter without MUJOCO_GL."""
    import os
    import re
    import subprocess
    import sys
    from pathlib import Path

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    snippet = re.search(r"## Gymnasium\n+```python\n(.*?)```", readme, re.S).group(1)
    code = "u, v, angle, width_px, class_id = 320.0, 240.0, 0.0, 10.0, -1\n" + snippet
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
