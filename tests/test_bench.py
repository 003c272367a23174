"""binpick bench's per-scene accounting: a trial's wall time beside its physics, render and IK time."""

from binpick.experiments.bench import bench_datagen, bench_scenes, scene_table


def test_a_trial_is_accounted_for_by_its_parts():
    report = bench_scenes(2, scene_ids=("bits-v0",))
    wall = report["bits-v0.seconds_per_trial"]
    physics, render, ik = (report[f"bits-v0.{k}_s_per_trial"] for k in ("physics", "render", "ik"))
    assert 0 < physics and 0 < render and 0 <= ik and physics + render + ik < wall
    assert report["bits-v0.simulated_s_per_trial"] > 0.1 and report["bits-v0.renders_per_trial"] >= 3
    assert report["bits-v0.overhead_pct"] > 0
    assert report["bits-v0.trials_per_min_1_worker"] > 0 and report["bits-v0.trials_per_min_2_workers"] > 0
    assert report["bits-v0.oracle_success"] == 1.0
    table = scene_table(report)
    assert table.splitlines()[2].startswith("| bits-v0 |") and "overhead over physics + render, %" in table


def test_the_whole_proposer_is_timed_beside_its_network():
    from binpick.experiments.proposer_bench import bench_proposers, proposer_table

    (row,) = bench_proposers(frames=1, repeats=1, shipped=(("csam-yolo", "bits-v0"),))
    assert row["proposer"] == "csam-yolo" and row["network_ms"] > 0 and row["propose_ms"] > 0
    assert row["ratio"] == row["propose_ms"] / row["network_ms"]
    assert proposer_table([row]).splitlines()[2].startswith("| csam-yolo | bits-v0 |")


def test_the_heap_bench_measures_a_small_heap(tmp_path):
    from binpick.experiments.heap_bench import run_heap_bench

    report = run_heap_bench(tmp_path, heaps=(("heap-mixed-v0", None, 20),), progress=False)
    row = report["heaps"][0]
    assert row["parts"] == 20 and row["pour_settle_wall_s"] > 0 and row["settle_sim_s"] > 0
    assert row["settled_realtime_factor"] > 0 and row["pick_realtime_factor"] > 0
    assert "| heap-mixed-v0 | 20 |" in (tmp_path / "heaps.md").read_text()


def test_datagen_throughput_is_measured_on_one_and_two_workers():
    report = bench_datagen(4)
    assert all(report[f"datagen_{kind}frames_per_s_{w}_workers"] > 0 for kind in ("", "steady_") for w in (1, 2))


def test_two_reports_are_compared_side_by_side(tmp_path):
    import json

    from binpick.experiments.cli import main

    before = {"datagen_steady_frames_per_s_2_workers": 10.0, "bits-v0.seconds_per_trial": 0.2,
              "bits-v0.physics_s_per_trial": 0.05, "bits-v0.overhead_pct": 100.0,
              "bits-v0.trials_per_min_2_workers": 400.0}
    after = {**before, "datagen_steady_frames_per_s_2_workers": 15.0, "bits-v0.seconds_per_trial": 0.15}
    for name, report in (("before", before), ("after", after)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "bench.json").write_text(json.dumps(report))
    assert main(["bench", "--compare", str(tmp_path / "before"), str(tmp_path / "after"), "--out",
                 str(tmp_path / "cmp")]) == 0
    table = (tmp_path / "cmp" / "compare.md").read_text()
    assert "| datagen frames/s once started, 2 workers | 10.0 | 15.0 |" in table
    assert "| bits-v0 | 0.20 / 0.15 | 0.05 / 0.05 | 100 / 100 | 400.0 / 400.0 |" in table
    assert main(["bench", "--compare", str(tmp_path / "nowhere"), str(tmp_path / "after")]) == 2
