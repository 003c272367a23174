import pytest

from experiments.cli import main


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["trials", "--scene", "nope-v0"], "valid: bin-v0"),
        (["trials", "--proposer", "nope"], "valid: oracle"),
        (["trials", "--set", "bogus=1"], "valid: workcell, robot, parts"),
        (["trials", "--set", "parts=-3"], "parts must be"),
        (["trials", "--set", "light=-0.5"], "light must be"),
        (["trials", "--set", "parts=lots"], "not a valid int"),
        (["trials", "--set", "parts"], "name=value"),
        (["trials", "--trials", "0"], "--trials"),
        (["trials", "--out", "/proc/binpick-cannot-write"], ""),
        (["nope"], "invalid choice"),
        (["train", "--model", "soe-yolov8-n", "--data", "d", "--out", "o", "--soe-set", "fusion=maybe"],
         "expects true, false or a number"),
        (["train", "--model", "yolov8-n", "--data", "d", "--out", "o", "--soe-set", "fusion=false"],
         "belong to the soe-yolov8 variant"),
        (["train", "--model", "soe-yolov8-n", "--data", "d", "--out", "o", "--soe-set", "p3=false"],
         "valid: boundary_attention"),
        (["trials", "--proposer", "yolov8-n", "--proposer-set", "backend=tpu"], "valid: torch, onnx"),
        (["trials", "--proposer", "yolox-shrink", "--proposer-set", "grasp=claw"], "valid: mask, aspect, suction"),
        (["train", "--model", "msgd", "--data", "d", "--out", "o", "--msgd-set", "backgrund=false"],
         "unknown msgd option 'backgrund'"),
        (["train", "--model", "msgd", "--data", "d", "--out", "o", "--folds", "5", "--split-by", "scene"],
         "valid: image, object"),
        (["train", "--model", "yolov8-n", "--data", "d", "--out", "o", "--folds", "5"], "belong to --model msgd"),
        (["measure", "anchors"], "needs --data"),
        (["trials", "--set", "sensor=kinect"], "valid: ideal, structured-light, active-stereo"),
        (["trials", "--set", "sensor.model=kinect"], "valid: ideal, structured-light, active-stereo, custom"),
        (["trials", "--proposer", "classical", "--proposer-set", "privileged=true"], "only the oracle"),
        (["report", "no-such-run", "--table", "scenes"], "not a run folder"),
        (["report", "docs/results", "--table", "nope"], "valid: scenes, runs, proposers, pairs, light, bits"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, needle, capsys):
    with pytest.raises(SystemExit) as e:
        raise SystemExit(main(argv))
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("binpick")
    assert needle in err
    assert "Traceback" not in err


def test_resume_with_another_config_is_refused_and_keeps_results(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["trials", "--trials", "1", "--set", "parts=3", "--out", str(out), "--no-progress"]) == 0
    before = (out / "attempts.jsonl").read_bytes()
    code = main(["trials", "--trials", "2", "--set", "parts=4", "--out", str(out), "--resume", "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another config" in err[0]
    assert (out / "attempts.jsonl").read_bytes() == before


@pytest.mark.parametrize("argv, needle", [
    (["trials", "--seed", "-1"], "--seed must be 0-4294967295"),
    (["datagen", "--seed", "-1", "--frames", "2", "--workers", "2", "--out", "OUT"], "--seed must be 0-4294967295"),
    (["datagen", "--frames", "1000000000000", "--out", "OUT"], "--frames must be 1-1,000,000"),
    (["calibrate", "--views", "100000"], "--views must be 6-200"),
])
def test_bounds_and_seeds_refused_before_any_work(argv, needle, tmp_path, capsys):
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err
    assert not (tmp_path / "out").exists()  # nothing claimed


def test_a_run_refused_at_its_start_leaves_no_claim(tmp_path, capsys):
    """The Jaco cannot reach household-v0's observation pose: refused in one line, and the corrected command
    then runs in the same folder (not refused as another config)."""
    out = str(tmp_path / "run")
    assert main(["trials", "--scene", "household-v0", "--set", "robot=jaco", "--trials", "1", "--out", out,
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot reach the start pose" in err[0]
    assert main(["trials", "--scene", "household-v0", "--set", "parts=2", "--trials", "1", "--out", out,
                 "--no-progress"]) == 0


@pytest.mark.parametrize("argv, needle", [
    (["trials", "--set", "tray_size=0.2"], "tray_size must be two sides"),
    (["trials", "--scene", "bags-v0", "--set", "robot=jaco"], "need robot=ur5e"),
    (["gallery", "--scenes", ","], "--scenes names no scene"),
    (["trials", "--set", "light.x=0.5"], "light has no fields"),
    (["gallery", "--out", "docs"], "--out must be a .png file"),
])
def test_former_tracebacks_are_one_line(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err
