"""Refusals that must leave a run folder usable (the bad-input corpus is tests/test_bad_input.py)."""

from binpick.experiments.cli import main


def test_resume_with_another_config_is_refused_and_keeps_results(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["trials", "--trials", "1", "--set", "parts=3", "--out", str(out), "--no-progress"]) == 0
    before = (out / "attempts.jsonl").read_bytes()
    code = main(["trials", "--trials", "2", "--set", "parts=4", "--out", str(out), "--resume", "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another config" in err[0]
    assert (out / "attempts.jsonl").read_bytes() == before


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


def test_only_binpicks_errors_become_one_line_a_bug_shows_its_traceback(monkeypatch, capsys):
    """The error tree (sim/errors.py) is bad input (exit 2) or a failed run (exit 1); anything else is a bug,
    which the command line must not dress up as bad input."""
    import pytest

    from binpick.experiments.commands import stats
    from binpick.sim.errors import DatasetError, SimulationInvalid

    def raising(error):
        def run(args):
            raise error
        return run

    monkeypatch.setattr(stats, "run", raising(DatasetError("d is not a binpick dataset")))
    assert main(["stats", "d"]) == 2
    monkeypatch.setattr(stats, "run", raising(SimulationInvalid("blew up")))
    assert main(["stats", "d"]) == 1
    assert capsys.readouterr().err.splitlines() == ["binpick: error: d is not a binpick dataset",
                                                    "binpick: error: blew up"]
    monkeypatch.setattr(stats, "run", raising(ValueError("a bug")))
    with pytest.raises(ValueError, match="a bug"):
        main(["stats", "d"])
