"""binpick installs one import name, and its wheel holds every subpackage and data file.

The wheel itself is built and run from a fresh venv by .ci/run; here the packaging config is checked against
the repository's files, and the import name against a user's folder holding packages of the rooms' names."""

from __future__ import annotations

import fnmatch
import subprocess
import sys
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parent.parent
ROOMS = ("sim", "detector", "controllers", "experiments", "assets")


def _setuptools() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]


def _tracked() -> list[str]:
    out = subprocess.run(["git", "ls-files", *ROOMS], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return out.split()


def test_every_folder_with_files_is_a_listed_package():
    config = _setuptools()
    assert config["package-dir"] == {"binpick": "."}
    folders = {str(Path(f).parent) for f in _tracked()}
    wanted = {"binpick." + folder.replace("/", ".") for folder in folders}
    assert sorted(wanted - set(config["packages"])) == []
    assert sorted(set(config["packages"]) - wanted - {"binpick"}) == []


def test_every_data_file_is_package_data():
    data = _setuptools()["package-data"]
    missing = []
    for f in _tracked():
        if f.endswith(".py"):
            continue
        package = "binpick." + str(Path(f).parent).replace("/", ".")
        if not any(fnmatch.fnmatch(Path(f).name, g) for g in data.get(package, [])):
            missing.append(f)
    assert missing == []


def test_binpick_imports_beside_a_users_own_rooms(tmp_path):
    """A user's project with its own sim/, detector/ and experiments/ packages: both import side by side."""
    for room in ("sim", "detector", "experiments"):
        (tmp_path / room).mkdir()
        (tmp_path / room / "__init__.py").write_text(f"OWNER = 'user {room}'\n")
    code = ("import sim, detector, experiments, binpick, binpick.sim.config, binpick.experiments.cli\n"
            "assert (sim.OWNER, detector.OWNER, experiments.OWNER) == ('user sim', 'user detector', "
            "'user experiments')\n"
            "import gymnasium\n"
            "assert 'binpick/Bin-v0' in gymnasium.registry and binpick.GYM_IDS['binpick/Bin-v0'] == 'bin-v0'\n"
            "print(binpick.sim.config.scene_config('bin-v0').parts)\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().isdigit()
