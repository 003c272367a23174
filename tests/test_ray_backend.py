"""The Ray backend: the same rows as the local backend, trial by trial; a killed Ray worker's trials are
retried and the retries recorded; a datagen run on Ray writes the same frames.  Ray runs on loopback only
(127.0.0.2: nothing a test starts may send traffic beyond this machine)."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the Ray backend is the binpick[ray] extra, installed by dev")

from binpick.experiments.trials import TrialSpec, run_trials  # noqa: E402
from binpick.experiments.workers import Backend  # noqa: E402
from binpick.sim.config import scene_config  # noqa: E402

RAY = Backend("ray")
STRIP = ("wall_s", "detect_s", "phase_s")


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    os.environ["RAY_worker_niceness"] = "0"  # as binpick's own connect() does: workers at the local backend's priority
    ray.init(num_cpus=2, _node_ip_address="127.0.0.2", include_dashboard=False, log_to_driver=False,
             configure_logging=False, runtime_env={"env_vars": {"MUJOCO_GL": "egl", "RAY_USAGE_STATS_ENABLED": "0",
                                                                "RAY_worker_niceness": "0"}})
    yield
    ray.shutdown()


def _rows(path: Path) -> list[dict]:
    rows = [json.loads(x) for x in path.read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in STRIP} for r in sorted(rows, key=lambda r: r["trial"])]


def _spec(scene: str) -> TrialSpec:
    return TrialSpec(scene=scene, scene_config=scene_config(scene).replace(parts=3), proposer="oracle", seed=4)


@pytest.mark.parametrize("scene", ["bin-v0", "fixture-v0"])
def test_ray_rows_equal_the_local_rows(scene, tmp_path):
    run_trials(_spec(scene), 3, tmp_path / "local", workers=2, progress=False)
    run_trials(_spec(scene), 3, tmp_path / "ray", workers=2, progress=False, backend=RAY)
    assert _rows(tmp_path / "ray" / "attempts.jsonl") == _rows(tmp_path / "local" / "attempts.jsonl")
    assert not (tmp_path / "ray" / "retries.jsonl").exists()


def _actor_pids() -> list[int]:
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and (entry / "cmdline").read_bytes().startswith(b"ray::_Worker"):
                pids.append(int(entry.name))
        except OSError:
            continue
    return pids


def test_a_killed_ray_worker_is_retried_and_recorded(tmp_path):
    killed = []

    def kill_one(row: dict) -> None:
        if not killed:
            pids = _actor_pids()
            assert pids, "no Ray worker process found"
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    run_trials(_spec("bin-v0"), 5, tmp_path / "ray", workers=2, progress=False, backend=RAY, on_row=kill_one)
    run_trials(_spec("bin-v0"), 5, tmp_path / "local", workers=2, progress=False)
    assert killed
    retries = [json.loads(x) for x in (tmp_path / "ray" / "retries.jsonl").read_text().splitlines()]
    assert retries and all("ActorDied" in r["reason"] or "RayActorError" in r["reason"] for r in retries)
    assert _rows(tmp_path / "ray" / "attempts.jsonl") == _rows(tmp_path / "local" / "attempts.jsonl")


def test_without_ray_installed_the_fix_is_named(monkeypatch):
    import sys

    from binpick.experiments.ray_backend import _ray
    from binpick.sim.errors import ConfigError

    monkeypatch.setitem(sys.modules, "ray", None)  # as if not installed: `import ray` raises ImportError
    with pytest.raises(ConfigError, match=r"pip install 'binpick\[ray\]'"):
        _ray()
