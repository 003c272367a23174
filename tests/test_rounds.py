"""binpick rounds: clutter removal on a heap, attempt after attempt on one heap; the figures follow from the
rows, a resumed run gives the rows an uninterrupted one gives, and a scene that is not a heap is refused."""

from __future__ import annotations

import json

import pytest

from binpick.controllers.judge import TrialRow
from binpick.experiments.cli import main
from binpick.experiments.rounds import FAILURES_TO_STOP, RoundSpec, read_rounds, run_rounds
from binpick.sim.config import scene_config
from binpick.sim.errors import ConfigError


def _spec(parts: int = 4) -> RoundSpec:
    return RoundSpec(scene="heap-mixed-v0", scene_config=scene_config("heap-mixed-v0").replace(parts=parts),
                     proposer="oracle", seed=3)


def _comparable(out) -> list[dict]:
    return [TrialRow.comparable(a) for r in read_rounds(out) for a in r["attempts"]]


def test_a_round_empties_the_heap_or_stops_and_its_figures_follow_from_its_rows(tmp_path):
    summary = run_rounds(_spec(), 2, tmp_path / "run", progress=False)
    records = read_rounds(tmp_path / "run")
    assert [r["round"] for r in records] == [0, 1]
    for r in records:
        attempts = r["attempts"]
        successes = sum(a["success"] for a in attempts)
        assert r["n_attempts"] == len(attempts) >= 1 and r["initial_parts"] == 4
        assert r["gsr"] == pytest.approx(successes / len(attempts)) and r["dr"] == pytest.approx(successes / 4)
        left = [4, *(a["remaining"] for a in attempts)]
        assert all(b <= a for a, b in zip(left, left[1:], strict=False)), "the heap only shrinks"
        if r["stop"] == "carrier empty":
            assert left[-1] == 0
        else:
            assert r["stop"] == f"{FAILURES_TO_STOP} failures in a row"
            assert not any(a["success"] for a in attempts[-FAILURES_TO_STOP:])
        assert r["picks_per_hour"] == pytest.approx(3600 * successes / r["motion_s"])
    assert summary["attempts"] == sum(r["n_attempts"] for r in records)
    assert (tmp_path / "run" / "remaining.png").stat().st_size > 1000
    assert len((tmp_path / "run" / "attempts.jsonl").read_text().splitlines()) == summary["attempts"]


def test_a_resumed_rounds_run_gives_the_rows_of_an_uninterrupted_one(tmp_path):
    run_rounds(_spec(3), 2, tmp_path / "whole", progress=False)
    run_rounds(_spec(3), 1, tmp_path / "parts", progress=False)
    path = tmp_path / "parts" / "rounds.jsonl"
    first = path.read_text()
    path.write_text(first + first.splitlines()[0][: len(first) // 2])  # a round torn mid-write by a kill
    run_rounds(_spec(3), 2, tmp_path / "parts", resume=True, progress=False)
    assert _comparable(tmp_path / "parts") == _comparable(tmp_path / "whole")
    assert [r["round"] for r in read_rounds(tmp_path / "parts")] == [0, 1]


def test_rounds_on_a_scene_that_is_not_a_heap_are_refused_in_one_line(capsys):
    with pytest.raises(ConfigError, match="rounds empty a heap: scene 'bin-v0' is a tray cell"):
        RoundSpec(scene="bin-v0", scene_config=scene_config("bin-v0"), proposer="oracle")
    assert main(["rounds", "--scene", "bin-v0", "--rounds", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "heap-v0 or heap-mixed-v0" in err[0]
    assert main(["rounds", "--scene", "heap-v0", "--max-attempts", "0"]) == 2
    json.dumps(_spec().to_dict())  # the recorded spec is plain JSON
