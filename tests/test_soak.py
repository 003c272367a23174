"""The soak: faults injected (settle blow-ups, workers killed from outside), every row kept once."""

import json

import pytest

from binpick.experiments.soak import run_soak


def test_soak_survives_blowups_and_killed_workers(tmp_path):
    out = tmp_path / "soak"
    summary = run_soak(out, 24, fault_rate=0.4, kill_rate=0.3, workers=2, progress=False, scene_ids=("bits-v0",))
    assert summary["crashes"] == 0 and summary["crash_messages"] == []
    assert summary["lost"] == 0 and summary["duplicated"] == 0 and summary["rows"] == 24
    assert summary["injected"] > 0 and summary["missed_faults"] == 0
    assert summary["sim_invalid"] == summary["injected"] + summary["uninjected_invalid"]
    assert summary["kills"] >= 1  # the first kill is drawn at row 1 (seeded); kills stop 8 rows before the end
    assert summary["memory"] and all(m["first_mb"] > 0 for m in summary["memory"])
    assert json.loads((out / "soak.json").read_text())["rows"] == 24
    assert "| all | 24 | 24 | 0 | 0 |" in (out / "soak.md").read_text()
    again = run_soak(out, 24, fault_rate=0.4, kill_rate=0.3, workers=2, progress=False, resume=True,
                     scene_ids=("bits-v0",))  # a finished soak resumes to the same rows
    assert again["rows"] == 24 and again["scenes"] == summary["scenes"]


def test_soak_refuses_what_it_cannot_do_before_any_work(tmp_path):
    """The command line refuses these while parsing (tests/test_bad_input.py); Python callers get the same."""
    for kwargs, message in (({"workers": 1}, "--workers must be 2-64"), ({"fault_rate": float("nan")}, "--fault-rate"),
                            ({"kill_rate": 0.9}, "--kill-rate must be a probability in")):
        with pytest.raises(ValueError, match=message):
            run_soak(tmp_path / "s", 5, progress=False, **kwargs)
        assert not (tmp_path / "s").exists()
