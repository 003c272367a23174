"""A full disk (fault.enospc=K: the K-th write fails half-way with ENOSPC): one line naming the file, nothing
torn left behind, an unfinished dataset refused until resumed, and the resumed run identical to a whole one."""

import json
from pathlib import Path

import pytest

from binpick.controllers.judge import TrialRow
from binpick.experiments.cli import main
from binpick.sim import files

DATAGEN = ["datagen", "--frames", "4", "--seed", "5", "--set", "parts=2", "--set", "width=160", "--set", "height=120",
           "--no-progress"]
TRIALS = ["trials", "--trials", "3", "--set", "parts=2", "--set", "width=160", "--set", "height=120", "--no-progress"]


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != "run.lock"}


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """An uninterrupted dataset and the number of writes it took."""
    root = tmp_path_factory.mktemp("disk") / "whole"
    with files.write_fault(10**9) as counter:
        assert main([*DATAGEN, "--out", str(root)]) == 0
        writes = counter["count"]
    return root, writes


@pytest.mark.parametrize("when", ["first frame", "second frame", "first export", "splits.json"])
def test_datagen_on_a_full_disk(when, whole, tmp_path, capsys):
    root, writes = whole
    # the faulted run counts from after its config.json: 4 frame records, the exports, splits.json last
    k = {"first frame": 1, "second frame": 2, "first export": 5, "splits.json": writes - 1}[when]
    out = tmp_path / "ds"
    capsys.readouterr()
    assert main([*DATAGEN, "--set", f"fault.enospc={k}", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"binpick: error: could not write {out}/") and \
        err[0].endswith(": No space left on device"), err
    assert not list(out.rglob("*.tmp"))  # no torn temporary file
    assert not (out / "splits.json").exists()
    assert main(["stats", str(out)]) == 2
    refusal = capsys.readouterr().err
    if k == 1:  # nothing written: the claim on the folder is withdrawn
        assert "not a binpick dataset (no config.json)" in refusal
    else:
        assert "the dataset is unfinished; rerun datagen with --resume" in refusal
    assert main([*DATAGEN, "--out", str(out), "--resume"]) == 0
    assert _files(out) == _files(root)


def test_trials_on_a_full_disk_resume_to_the_same_rows(tmp_path, capsys):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert main([*TRIALS, "--out", str(whole)]) == 0
    assert main([*TRIALS, "--set", "fault.enospc=2", "--out", str(cut)]) == 2  # the second row fails half-way
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"binpick: error: could not write {cut}/attempts.jsonl: No space left on device"]
    assert not (cut / "attempts.jsonl").read_bytes().endswith(b"\n")  # the torn row is there ...
    assert main([*TRIALS, "--out", str(cut), "--resume"]) == 0  # ... and cut off on resume (without the fault)

    def rows(d):
        return [TrialRow.comparable(json.loads(line)) for line in (d / "attempts.jsonl").read_text().splitlines()]
    assert rows(cut) == rows(whole)
    assert json.loads((cut / "config.json").read_text()) == json.loads((whole / "config.json").read_text())
