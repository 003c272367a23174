import json
import os

import pytest

from binpick.controllers.judge import TrialRow
from binpick.experiments.trials import TrialRunner, TrialSpec, run_trials
from binpick.sim.config import SceneConfig

SPEC = TrialSpec(scene="bin-v0", scene_config=SceneConfig(parts=6), proposer="oracle", seed=0)


@pytest.fixture(scope="module")
def runner():
    r = TrialRunner(SPEC)
    yield r
    r.close()


def test_short_seeded_oracle_run_succeeds(runner):
    rows = [runner.run(i) for i in range(3)]
    assert [r["outcome"] for r in rows] == ["SUCCESS"] * 3, [r["reason"] for r in rows]
    for r in rows:
        assert r["center_error_px"] == pytest.approx(0.0, abs=1e-6)
        assert r["phase_s"]["HOLD"] == pytest.approx(1.0, abs=0.011)


def test_same_seed_same_outcome(runner):
    a, b = runner.run(5), TrialRunner(SPEC).run(5)
    strip = TrialRow.comparable
    assert strip(a) == strip(b)


def test_center_noise_is_measured_as_center_error():
    spec = TrialSpec(scene="bin-v0", scene_config=SceneConfig(parts=4), proposer="oracle",
                     proposer_args={"noise_px": 3.0}, seed=0)
    row = TrialRunner(spec).run(0)
    assert 0.1 < row["center_error_px"] < 15
    assert row["center_error_mm"] == pytest.approx(1000 * row["center_error_px"] * 0.68 / 1083, rel=0.02)


def test_killed_run_resumes_without_losing_trials(tmp_path):
    run_trials(SPEC, 2, tmp_path, progress=False)
    rows_path = tmp_path / "attempts.jsonl"
    with open(rows_path, "a") as f:  # a run killed mid-write leaves a torn line
        f.write('{"trial": 2, "outc')
    with pytest.raises(ValueError, match="--resume"):
        run_trials(SPEC, 3, tmp_path, progress=False)
    summary = run_trials(SPEC, 3, tmp_path, resume=True, progress=False)
    rows = [json.loads(line) for line in rows_path.read_text().splitlines()]
    assert sorted(r["trial"] for r in rows) == [0, 1, 2]
    assert summary["trials"] == 3
    saved = json.loads((tmp_path / "summary.json").read_text())
    for key in ("trials", "success_rate", "success_by_class", "center_error_px", "center_error_mm", "failures",
                "seconds_per_trial"):
        assert key in saved
    assert {"mean", "median"} <= set(saved["center_error_px"])


def test_rows_hold_every_draw_and_report_breaks_a_run_down_by_light(tmp_path, capsys):
    from binpick.experiments.cli import main
    from binpick.sim.config import RandomizationConfig

    cfg = SceneConfig(parts=3, width=320, height=240,
                      randomize=RandomizationConfig(light_levels=(1.0, 0.4), light_dir_deg=20, colours=True,
                                                    surfaces=True, camera_mm=5, camera_deg=1))
    spec = TrialSpec(scene="bin-v0", scene_config=cfg, proposer="classical", seed=4)
    run_trials(spec, 6, tmp_path / "run", progress=False)
    rows = [json.loads(line) for line in (tmp_path / "run" / "attempts.jsonl").read_text().splitlines()]
    draws = [r["draws"] for r in rows]
    assert {d["light_level"] for d in draws} == {1.0, 0.4}
    assert all(len(d["part_rgba"]) == 3 and d["surfaces"] and len(d["light_dir"]) == 3 for d in draws)
    assert all(0 < max(map(abs, d["camera_offset_mm"])) <= 5 and d["sensor_seed"][0] == r["seed"]
               for d, r in zip(draws, rows, strict=True))
    assert main(["report", str(tmp_path / "run"), "--by", "light"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert [line.split(" | ")[2] for line in table[2:]] == ["1", "0.4"]  # one row per drawn level, brightest first
    assert any(r["success"] for r in rows)  # the report draws where the successful attempts' time went
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "old.md").write_text("a file of before")
    os.utime(tmp_path / "rep" / "old.md", (0, 0))
    assert main(["report", str(tmp_path / "run"), "--out", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "phases.png").stat().st_size > 0
    assert "(phases.png)" in (tmp_path / "rep" / "report.md").read_text()
    said = capsys.readouterr().out.splitlines()[-1]  # what it wrote, not what the folder held before
    assert said == f"report in {tmp_path / 'rep'}/ (closed_loop.csv, failures.csv, phases.png, report.md)", said


def test_a_second_run_on_the_same_folder_is_refused_and_rows_count_once(tmp_path):
    from binpick.sim import files

    spec = TrialSpec(scene="bin-v0", scene_config=SceneConfig(parts=2, width=160, height=120), proposer="oracle")
    out = tmp_path / "run"
    with files.run_lock(out), pytest.raises(ValueError, match=r"in use by another binpick run \(pid \d+\)"):
        run_trials(spec, 1, out, progress=False)
    summary = run_trials(spec, 2, out, progress=False)  # the lock is released: the folder is free again
    rows = (out / "attempts.jsonl").read_text()
    (out / "attempts.jsonl").write_text(rows + rows)  # the same trials appended twice
    assert run_trials(spec, 2, out, resume=True, progress=False)["trials"] == summary["trials"] == 2


@pytest.mark.parametrize("kwargs, needle", [({"trials": 10**12}, "--trials must be 1-1,000,000"),
                                            ({"trials": 2, "workers": 1000}, "--workers must be 1-64"),
                                            ({"trials": 2, "video": 5}, "--video must be 0-2")])
def test_counts_are_bounded_before_any_work(tmp_path, kwargs, needle):
    spec = TrialSpec(scene="bin-v0", scene_config=SceneConfig(parts=2), proposer="oracle")
    with pytest.raises(ValueError, match=needle):
        run_trials(spec, out=tmp_path / "run", progress=False, **kwargs)
    assert not (tmp_path / "run").exists()


def test_a_worker_that_cannot_start_fails_the_run_with_its_reason(tmp_path):
    """A proposer whose weights file is missing fails in every worker: the run ends with that error, once,
    instead of the pool starting workers forever."""
    spec = TrialSpec(scene="bin-v0", scene_config=SceneConfig(parts=2, width=160, height=120), proposer="oracle")
    object.__setattr__(spec, "proposer", "yolov8-n")
    object.__setattr__(spec, "proposer_args", {"weights": str(tmp_path / "missing.pt")})
    with pytest.raises(Exception, match="missing.pt"):
        run_trials(spec, 2, tmp_path / "run", workers=2, progress=False)


def test_a_blow_up_while_settling_is_a_sim_invalid_trial(tmp_path):
    from binpick.sim.config import FaultConfig

    cfg = SceneConfig(parts=2, width=160, height=120, fault=FaultConfig(settle_blowup=1.0))
    summary = run_trials(TrialSpec(scene="bin-v0", scene_config=cfg, proposer="oracle"), 2, tmp_path / "r",
                         progress=False)
    assert summary["failures"] == {"SIM_INVALID": 2} and summary["successes"] == 0


def test_a_worker_that_dies_ends_the_run_keeping_what_finished(tmp_path):
    from binpick.sim.config import FaultConfig
    from binpick.sim.errors import WorkerDied

    small = SceneConfig(parts=2, width=160, height=120)
    spec = TrialSpec(scene="bin-v0", scene_config=small.replace(fault=FaultConfig(worker_exit=2)), proposer="oracle")
    with pytest.raises(WorkerDied, match="rerun with --resume"):
        run_trials(spec, 4, tmp_path / "run", workers=2, progress=False)
    rows = (tmp_path / "run" / "attempts.jsonl").read_text().splitlines()
    assert all(json.loads(r)["trial"] != 2 for r in rows)  # the dead worker's trial is not recorded


def test_a_run_resumed_with_another_weights_file_behind_the_same_name_is_refused(tmp_path):
    """The rows of one run come from one weights file: replacing the file between a killed run and its --resume
    (as shipping a new best seed does) is refused with one line, and the unchanged file resumes."""
    import torch

    from binpick.detector.weights_file import WEIGHTS_DIR, load_weights, save_weights
    from binpick.sim.errors import RunFolderError

    weights, shipped = tmp_path / "w.pt", (WEIGHTS_DIR / "yolov8-n.pt").read_bytes()
    weights.write_bytes(shipped)
    spec = TrialSpec(scene="bin-v0", scene_config=SceneConfig(parts=2, width=160, height=120), proposer="yolov8-n",
                     proposer_args={"weights": str(weights)})
    out = tmp_path / "run"
    run_trials(spec, 1, out, progress=False)
    recorded = json.loads((out / "proposer.json").read_text())
    assert recorded["proposer_weights"] == load_weights(weights).weights_sha256
    assert json.loads((out / "summary.json").read_text())["proposer_weights"] == recorded["proposer_weights"]
    net = load_weights(weights)
    with torch.no_grad():
        next(p for p in net.parameters()).add_(0.01)
    save_weights(net, weights, net.weights_extra)  # the same name, recipe and options; other weights
    with pytest.raises(RunFolderError, match=r"run holds rows of another weights of this proposer .*use a new --out"):
        run_trials(spec, 2, out, resume=True, progress=False)
    assert len((out / "attempts.jsonl").read_text().splitlines()) == 1  # nothing written by the refused run
    weights.write_bytes(shipped)
    assert run_trials(spec, 2, out, resume=True, progress=False)["trials"] == 2


def test_rows_rebuilt_without_a_proposer_record_are_checked_against_their_summary(tmp_path):
    """A folder rebuilt from shipped rows (config.json, attempts.jsonl and summary.json, no proposer.json) made by
    another recipe of the proposer is refused; its own recipe resumes."""
    from binpick.sim.errors import RunFolderError

    spec = TrialSpec(scene="bin-v0", scene_config=SceneConfig(parts=2, width=160, height=120), proposer="oracle")
    out = tmp_path / "run"
    run_trials(spec, 1, out, progress=False)
    (out / "proposer.json").unlink()
    summary = json.loads((out / "summary.json").read_text())
    (out / "summary.json").write_text(json.dumps({**summary, "proposer_recipe": "12 epochs x 60 iters, seed 0"}))
    with pytest.raises(RunFolderError, match=r"another recipe of this proposer \('12 epochs x 60 iters, seed 0', "
                                             r"now '-'"):
        run_trials(spec, 2, out, resume=True, progress=False)
    (out / "summary.json").write_text(json.dumps(summary))
    assert run_trials(spec, 2, out, resume=True, progress=False)["trials"] == 2
    assert (out / "proposer.json").is_file()
