"""Outside proposers: the example plugin package installed (examples/my_proposer), found by its entry-point
name, run in closed loop with 2 spawned workers and in eval; a MODULE:FACTORY path; a plugin wrapping a
built-in proposer through make_proposer."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from binpick.detector.proposer import make_proposer
from binpick.experiments.datagen import DatagenSpec, generate
from binpick.sim.config import SceneConfig

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "my_proposer"


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict:
    """The example package pip-installed (no network: no build isolation, no dependencies) into its own
    site folder; the environment for binpick processes that see it, as if installed in the venv."""
    import shutil

    site, source = tmp_path_factory.mktemp("site"), tmp_path_factory.mktemp("src") / "my_proposer"
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--target", str(site), str(source)], check=True, capture_output=True, timeout=300)
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]),
            "MUJOCO_GL": "egl"}


def _binpick(env: dict, *argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "binpick.experiments.cli", *argv], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_binpick_proposers_lists_the_installed_plugin(installed, tmp_path):
    r = _binpick(installed, "proposers", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    line = next(x for x in r.stdout.splitlines() if x.startswith("| depth-top |"))
    assert "entry point of binpick-my-proposer 0.1.0" in line and "my_proposer:DepthTopProposer" in line
    assert "min_height_m=0.001" in line
    assert "| oracle | built-in |" in r.stdout


def test_the_installed_plugin_runs_by_name_with_two_workers(installed, tmp_path):
    r = _binpick(installed, "trials", "--scene", "bin-v0", "--proposer", "depth-top", "--trials", "4",
                 "--workers", "2", "--no-progress", "--out", "run", "--set", "parts=6", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(x) for x in (tmp_path / "run" / "attempts.jsonl").read_text().splitlines()]
    assert sorted(row["trial"] for row in rows) == [0, 1, 2, 3]
    assert {row["proposer"] for row in rows} == {"depth-top"}
    assert all(row["candidate"] is not None for row in rows)  # it saw the parts in depth and proposed
    bad = _binpick(installed, "trials", "--proposer", "depth-top", "--proposer-set", "min_height=1", cwd=tmp_path)
    assert bad.returncode == 2 and "valid: min_height_m, max_height_m, min_area_px, margin_px" in bad.stderr


def test_the_installed_plugin_runs_in_eval(installed, tmp_path):
    data = tmp_path / "data"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=4, width=320, height=240), frames=4,
                         sequence_length=2, seed=5, split_ratios=(1, 0, 1)), data, progress=False)
    r = _binpick(installed, "eval", "--proposer", "depth-top", "--data", str(data), "--split", "test",
                 "--out", "eval", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert metrics["proposer"] == "depth-top" and metrics["frames"] == 2


def test_a_module_path_of_the_working_folder_runs_without_installing(tmp_path):
    """`--proposer my_proposer:DepthTopProposer` from the folder that holds the package (the binpick command
    puts the working folder on the import path, its workers too)."""
    env = {**os.environ, "MUJOCO_GL": "egl"}
    r = _binpick(env, "trials", "--proposer", "my_proposer:DepthTopProposer", "--trials", "2", "--workers", "2",
                 "--no-progress", "--out", str(tmp_path / "run"), "--set", "parts=6", cwd=EXAMPLE)
    assert r.returncode == 0, r.stderr
    rows = (tmp_path / "run" / "attempts.jsonl").read_text().splitlines()
    assert {json.loads(x)["proposer"] for x in rows} == {"my_proposer:DepthTopProposer"}


class NoisyOracle:
    """A plugin that wraps a built-in proposer: the oracle, its centres shifted by a fixed offset."""

    privileged = True

    def __init__(self, shift_px: float = 3.0):
        self.inner, self.shift_px = make_proposer("oracle"), shift_px

    def propose(self, observation, truth):
        import dataclasses

        return [dataclasses.replace(c, u=c.u + self.shift_px) for c in self.inner.propose(observation, truth)]


def test_a_plugin_can_wrap_a_built_in_proposer(settled_scene):
    from binpick.detector.proposer import propose
    from binpick.sim.observation import capture

    obs, truth, _ = capture(settled_scene)
    wrapped = make_proposer(f"{__name__}:NoisyOracle", shift_px=5.0)
    plain = propose(make_proposer("oracle"), obs, truth)
    shifted = propose(wrapped, obs, truth)
    assert [round(c.u - p.u, 6) for c, p in zip(shifted, plain, strict=True)] == [5.0] * len(plain)
