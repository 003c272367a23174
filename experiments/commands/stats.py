"""`binpick stats`: dataset statistics (experiments.stats.write_stats)."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.cli_options import out_path

NAME = "stats"
HELP = "dataset statistics (S0 Fig. 3): area histogram, centre density, occlusion"


def add_arguments(p) -> None:
    p.add_argument("data", type=Path, help="dataset folder made by `binpick datagen`")
    out_path(p, "folder for the PNG and JSON (default DATA/stats)")


def run(args) -> int:
    import json

    from binpick.experiments.stats import write_stats

    out = args.out or args.data / "stats"
    print(json.dumps(write_stats(args.data, out), indent=2))
    print(f"wrote {out}/dataset_stats.png and dataset_stats.json")
    return 0
