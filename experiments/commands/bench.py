"""`binpick bench`: speed figures (experiments.bench), detector latency (experiments.detector_bench), heaps
(experiments.heap_bench) or the fault-injected soak (experiments.soak)."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.cli_options import Number, add_seed, add_workers, out_path
from binpick.experiments.limits import MAX_BENCH_RUNS, MAX_SOAK_TRIALS

NAME = "bench"
HELP = "measure physics, rendering, IK and trial speed; write JSON + Markdown"


def add_arguments(p) -> None:
    out_path(p, "report folder", default=Path("bench"))
    p.add_argument("--trials", type=Number(1, MAX_BENCH_RUNS), default=10, help="bin-v0 trials per worker setting")
    p.add_argument("--scene-trials", type=Number(1, MAX_BENCH_RUNS), default=3,
                   help="oracle trials per scene for seconds per trial")
    p.add_argument("--detectors", action="store_true",
                   help="instead: size and batch-1 CPU latency of every detector variant, torch and ONNX Runtime")
    p.add_argument("--runs", type=Number(1, MAX_BENCH_RUNS), default=100,
                   help="--detectors: timed runs per model (median reported)")
    p.add_argument("--heaps", action="store_true",
                   help="instead: pouring, settling and picking heaps of 50, 100 and 200 parts (heaps.md)")
    p.add_argument("--soak", type=Number(1, MAX_SOAK_TRIALS), metavar="N",
                   help="instead: N oracle trials across every scene with faults injected (docs/DESIGN.md, Soak)")
    p.add_argument("--fault-rate", type=Number(0.0, 0.5, float), default=0.01,
                   help="--soak: probability a trial's settling blows up")
    p.add_argument("--kill-rate", type=Number(0.0, 0.5, float), default=0.002,
                   help="--soak: probability a worker is killed after a row")
    add_workers(p, low=2, default=2)
    add_seed(p, "--soak: run seed; --heaps: the heaps' scene seed")
    p.add_argument("--resume", action="store_true", help="--soak: continue the soak in --out")
    p.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"),
                   help="instead: two reports' folders (bench.json of one machine) side by side, in --out/compare.md")


def run(args) -> int:
    if args.detectors:
        from binpick.experiments.detector_bench import bench_detectors

        print(bench_detectors(args.out, runs=args.runs)["markdown"])
    elif args.heaps:
        from binpick.experiments.heap_bench import run_heap_bench

        print(run_heap_bench(args.out, seed=args.seed)["markdown"])
    elif args.compare:
        from binpick.experiments.bench import compare_reports

        print(compare_reports(*args.compare, args.out), end="")
    elif args.soak is not None:
        from binpick.experiments.soak import run_soak

        print(run_soak(args.out, args.soak, seed=args.seed, fault_rate=args.fault_rate, kill_rate=args.kill_rate,
                       workers=args.workers, resume=args.resume)["markdown"])
    else:
        from binpick.experiments.bench import run_bench

        print(run_bench(args.out, trials=args.trials, scene_trials=args.scene_trials)["markdown"])
    return 0
