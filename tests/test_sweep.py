"""binpick sweep: a grid of ordinary trial runs on the same trial seeds, resumable, tabulated and paired."""

from __future__ import annotations

import json
import shutil

import pytest

from binpick.experiments.cli import main
from binpick.experiments.sweep_spec import Condition, SweepSpec, grid_conditions, read_spec
from binpick.sim.errors import ConfigError

GRID = ["--scenes", "bin-v0", "--proposers", "oracle,classical", "--grid", "light=1.0,0.5", "--grid", "parts=3",
        "--trials", "2", "--no-progress"]


def _rows(path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines()]


def _same(a: list[dict], b: list[dict]) -> bool:
    strip = ("wall_s", "detect_s", "phase_s")
    return [{k: v for k, v in r.items() if k not in strip} for r in sorted(a, key=lambda r: r["trial"])] == \
        [{k: v for k, v in r.items() if k not in strip} for r in sorted(b, key=lambda r: r["trial"])]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s"
    assert main(["sweep", *GRID, "--out", str(out)]) == 0
    return out


def test_every_cell_is_an_ordinary_run_on_the_same_trial_seeds(sweep, tmp_path):
    cells = sorted(sweep.glob("cells/*/*/*/attempts.jsonl"))
    assert len(cells) == 4
    seeds = {tuple(r["seed"] for r in sorted(_rows(c), key=lambda r: r["trial"])) for c in cells}
    assert len(seeds) == 1  # paired: every cell ran the same two trial seeds
    alone = tmp_path / "alone"
    assert main(["trials", "--proposer", "classical", "--set", "light=0.5", "--set", "parts=3", "--trials", "2",
                 "--no-progress", "--out", str(alone)]) == 0
    assert _same(_rows(alone / "attempts.jsonl"),
                 _rows(sweep / "cells" / "bin-v0" / "classical" / "light=0.5_parts=3" / "attempts.jsonl"))


def test_the_sweep_writes_its_tables_plot_and_pairs(sweep):
    summary = json.loads((sweep / "sweep.json").read_text())
    assert {(c["proposer"], c["condition"]) for c in summary["cells"]} == \
        {(p, f"light={v} parts=3") for p in ("oracle", "classical") for v in ("1.0", "0.5")}
    assert all(c["trials"] == 2 for c in summary["cells"])
    assert [(p["a"], p["b"]) for p in summary["pairs"]] == [("classical", "oracle")] * 2
    text = (sweep / "sweep.md").read_text()
    for title in ("first-attempt success", "grasp-centre error", "jitter", "paired on the same trials"):
        assert title in text
    csv = (sweep / "tables" / "success.csv").read_text().splitlines()
    assert csv[0] == 'scene,proposer,"light=1.0 parts=3","light=0.5 parts=3"' and len(csv) == 3
    assert (sweep / "sweep.png").stat().st_size > 10_000


def test_a_killed_sweep_resumes_to_the_same_rows(sweep, tmp_path, capsys):
    import shutil

    again = tmp_path / "again"
    shutil.copytree(sweep, again)
    last = again / "cells" / "bin-v0" / "classical" / "light=0.5_parts=3" / "attempts.jsonl"
    last.write_text(last.read_text().splitlines()[0] + "\n")  # killed during its last trial
    (again / "sweep.json").unlink()
    assert main(["sweep", *GRID, "--out", str(again)]) == 2  # without --resume: refused
    assert "pass --resume" in capsys.readouterr().err
    assert main(["sweep", *GRID, "--out", str(again), "--resume"]) == 0
    for cell in sweep.glob("cells/*/*/*/attempts.jsonl"):
        assert _same(_rows(cell), _rows(again / cell.relative_to(sweep)))
    changed = [*GRID[:-3], "--trials", "3", "--no-progress"]
    assert main(["sweep", *changed, "--out", str(again), "--resume"]) == 2
    assert "differs in: trials" in capsys.readouterr().err


def test_a_spec_file_with_named_conditions(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text('scenes = ["bin-v0", "conveyor-v0"]\nproposers = ["oracle"]\ntrials = 5\n'
                    '[[condition]]\nname = "normal"\n'
                    '[[condition]]\nname = "blur 5 px"\nset = { "sensor.blur_px" = 5 }\n')
    spec = read_spec(path)
    assert spec.conditions == (Condition("normal"), Condition("blur 5 px", {"sensor.blur_px": "5"}))
    cells = spec.cells(tmp_path)
    assert [c[3].scene_config.sensor.blur_px for c in cells] == [0, 5, 0, 5]
    assert grid_conditions({}) == (Condition("normal"),)
    with pytest.raises(ConfigError, match="given twice"):
        SweepSpec(scenes=("bin-v0", "bin-v0"), proposers=("oracle",))


def test_a_shipped_sweep_gives_the_same_table(sweep, tmp_path, capsys):
    from binpick.experiments.readme_tables import readme_table

    assert main(["report", str(sweep), "--ship", str(tmp_path)]) == 0
    shipped = tmp_path / sweep.name
    assert len(list(shipped.glob("cells/*/*/*/attempts.jsonl.gz"))) == 4
    assert not list(shipped.glob("cells/*/*/*/attempts.jsonl"))
    table = readme_table([shipped], "sweep")
    assert table == readme_table([sweep], "sweep")
    assert "**bin-v0**" in table and "| classical |" in table and "light=0.5 parts=3" in table
    with pytest.raises(ConfigError, match="one sweep folder"):
        readme_table([sweep / "cells" / "bin-v0" / "oracle"], "sweep")
    # A sweep still running (no sweep.json yet) ships the cells it has begun, so a long one is kept as it goes.
    begun = tmp_path / "begun"
    shutil.copytree(sweep, begun / sweep.name)
    (begun / sweep.name / "sweep.json").unlink()
    assert main(["report", str(begun / sweep.name), "--ship", str(tmp_path / "partial")]) == 0
    assert len(list((tmp_path / "partial" / sweep.name).glob("cells/*/*/*/attempts.jsonl.gz"))) == 4


def test_the_shipped_s0_robustness_spec():
    from binpick.experiments.sweep_spec import spec_path

    spec = read_spec(spec_path("s0-robustness"))
    assert spec.scenes == ("bin-dense-v0", "conveyor-v0") and spec.trials == 200
    assert spec.proposers == ("oracle", "classical", "yolov8-n", "yolov8-p2-n", "soe-yolov8-n")
    configs = {c.name: spec.trial_spec("bin-dense-v0", "oracle", c).scene_config for c in spec.conditions}
    assert [configs[f"light {p}%"].light for p in (80, 60, 40)] == [0.8, 0.6, 0.4]
    assert configs["blur 5 px"].sensor.blur_px == 5 and configs["occlusion 30%"].occlusion == 0.3
    assert SweepSpec.from_dict(spec.to_dict()) == spec
    closed_loop = read_spec(spec_path("s0-closed-loop"))  # the best seeds' closed loop (issue 19)
    assert closed_loop.scenes == ("bin-dense-v0", "fixture-v0", "conveyor-v0") and closed_loop.trials == 200
    assert closed_loop.proposers == ("oracle", "yolov8-n", "yolov8-p2-n", "soe-yolov8-n")
    assert [c.name for c in closed_loop.conditions] == ["normal"]
    with pytest.raises(ConfigError, match="shipped: s0-closed-loop, s0-robustness"):
        spec_path("no-such-sweep")
