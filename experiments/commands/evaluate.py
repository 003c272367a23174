"""`binpick eval`: a proposer over a dataset split (experiments.eval_run.evaluate)."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.cli_options import add_proposer, out_path, proposer_args

NAME = "eval"
HELP = "run a proposer over a dataset split: COCO AP, small-object AP, Cornell, latency"


def add_arguments(p) -> None:
    add_proposer(p)
    p.add_argument("--data", type=Path, required=True, help="dataset folder made by `binpick datagen`")
    p.add_argument("--split", default="test", help="train, val or test (default test)")
    out_path(p, "folder for metrics.json, metrics.md and plots", required=True)


def run(args) -> int:
    from binpick.experiments.eval_run import evaluate

    metrics = evaluate(args.proposer, args.data, args.split, args.out, proposer_args(args))
    print(metrics["table"])
    print(f"metrics in {args.out}/ (metrics.json, metrics.md, pr_curve.png, ap_by_size.png, examples.png)")
    return 0
