"""`binpick trials`: seeded first-attempt grasp trials (experiments.trials.run_trials)."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.cli_options import (
    Number,
    add_backend,
    add_proposer,
    add_resume,
    add_scene,
    add_seed,
    add_workers,
    backend_of,
    proposer_args,
    scene_config_of,
)
from binpick.experiments.limits import MAX_TRIALS

NAME = "trials"
HELP = "run seeded first-attempt grasp trials and print the success table"


def add_arguments(p) -> None:
    add_scene(p)
    add_proposer(p)
    p.add_argument("--trials", type=Number(1, MAX_TRIALS), default=10, help="number of trials (default 10)")
    add_seed(p, "run seed; trial seeds derive from it")
    add_workers(p)
    add_backend(p)
    p.add_argument("--out", type=Path, default=None, help="results folder (default runs/SCENE_PROPOSER_seedS_TIME)")
    p.add_argument("--video", type=Number(0, MAX_TRIALS), default=0, metavar="K",
                   help="record the first K trials as MP4 (view camera)")
    add_resume(p, "run")


def run(args) -> int:
    import time

    from binpick.experiments.trials import TrialSpec, run_trials

    config = scene_config_of(args)
    out = args.out or Path("runs") / f"{args.scene}_{args.proposer}_seed{args.seed}_{time.strftime('%Y%m%d-%H%M%S')}"
    spec = TrialSpec(scene=args.scene, scene_config=config, proposer=args.proposer,
                     proposer_args=proposer_args(args), seed=args.seed)
    summary = run_trials(spec, args.trials, out, workers=args.workers, resume=args.resume, video=args.video,
                         backend=backend_of(args),
                         progress=not args.no_progress)
    print(summary["table"])
    videos = f", videos/ (MP4 of the first {args.video} trials)" if args.video else ""
    print(f"results in {out}/ (attempts.jsonl, summary.json, summary.md{videos})")
    return 0
