"""`binpick seeds SPEC`: detectors trained with several training seeds and evaluated, mean and interval over
seeds (experiments.seed_study)."""

from __future__ import annotations

from binpick.experiments.cli_options import add_device, add_resume, add_workers, out_path

NAME = "seeds"
HELP = ("train each detector of a seed study with every training seed, evaluate each on the held-out test sets, "
        "and tabulate mean and 95%% interval over seeds")


def add_arguments(p) -> None:
    p.add_argument("spec", help="seed study spec: a TOML file (the format is in experiments/seed_study_spec.py) or "
                   "the name of a shipped one (s0-seeds)")
    add_workers(p)
    out_path(p, "study folder", required=True)
    add_device(p)
    add_resume(p, "seed study")


def run(args) -> int:
    from binpick.experiments.seed_study import run_study
    from binpick.experiments.seed_study_spec import read_spec, spec_path

    run_study(read_spec(spec_path(args.spec)), args.out, workers=args.workers, resume=args.resume,
              progress=not args.no_progress, device=args.device)
    print((args.out / "seeds.md").read_text(encoding="utf-8"))
    print(f"seed study in {args.out}/ (train/, eval/, seeds.md, seeds.json, seeds.png)")
    return 0
