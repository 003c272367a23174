"""`binpick suite --proposer NAME`: the versioned benchmark protocol (experiments.suite)."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.cli_options import (
    add_backend,
    add_proposer,
    add_resume,
    add_workers,
    backend_of,
    out_path,
    proposer_args,
)

NAME = "suite"
HELP = "run the fixed benchmark protocol (every scene, published trial seeds) for one proposer"


def add_arguments(p) -> None:
    add_proposer(p)
    p.add_argument("--version", default="v1", help="suite version: experiments/suites/VERSION.toml")
    p.add_argument("--suite-file", type=Path, default=None, help="a suite file of your own instead of --version")
    add_workers(p)
    add_backend(p)
    out_path(p, "results folder (default runs/suite-VERSION_PROPOSER)")
    add_resume(p, "suite run")


def run(args) -> int:
    from binpick.experiments.suite import read_suite, run_suite, suite_path

    suite = read_suite(args.suite_file or suite_path(args.version))
    out = args.out or Path("runs") / f"suite-{suite.version}_{args.proposer.replace(':', '_')}"
    record = run_suite(suite, args.proposer, out, proposer_args(args), workers=args.workers, resume=args.resume,
                       progress=not args.no_progress, backend=backend_of(args))
    for scene, s in record["scenes"].items():
        lo, hi = s["success_ci95"]
        print(f"{scene}: {100 * s['success']:.1f}% ({100 * lo:.0f}-{100 * hi:.0f}) of {s['trials']}")
    print(f"suite {suite.version} (sha256 {suite.sha256[:12]}) in {out}/ (suite.json, one run folder per scene)")
    return 0
