"""`binpick rounds`: clutter-removal rounds on a heap (experiments.rounds.run_rounds)."""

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

NAME = "rounds"
HELP = "clutter-removal rounds on a heap: attempts until empty or two failures; GSR, DR, picks per hour"


def add_arguments(p) -> None:
    from binpick.experiments.rounds import MAX_ROUND_ATTEMPTS, MAX_ROUNDS

    add_scene(p)
    add_proposer(p)
    p.add_argument("--rounds", type=Number(1, MAX_ROUNDS), default=5, help="number of rounds (default 5)")
    p.add_argument("--max-attempts", type=Number(1, MAX_ROUND_ATTEMPTS), default=None,
                   help="cap of attempts per round (default: the parts poured and 10 more)")
    add_seed(p, "run seed; the rounds' heap seeds derive from it")
    add_workers(p)
    add_backend(p)
    p.add_argument("--out", type=Path, default=None, help="results folder (default runs/rounds_SCENE_PROPOSER_seedS)")
    p.add_argument("--video", action="store_true", help="record round 0 as MP4 (view camera)")
    add_resume(p, "rounds run")


def run(args) -> int:
    from binpick.experiments.rounds import RoundSpec, run_rounds

    spec = RoundSpec(scene=args.scene, scene_config=scene_config_of(args), proposer=args.proposer,
                     proposer_args=proposer_args(args), seed=args.seed, max_attempts=args.max_attempts)
    out = args.out or Path("runs") / f"rounds_{args.scene}_{args.proposer}_seed{args.seed}"
    summary = run_rounds(spec, args.rounds, out, workers=args.workers, resume=args.resume,
                         progress=not args.no_progress, video=args.video, backend=backend_of(args))
    print(summary["table"])
    videos = ", videos/round_0000.mp4" if args.video else ""
    print(f"results in {out}/ (rounds.jsonl, attempts.jsonl, summary.json, summary.md, remaining.png{videos})")
    return 0
