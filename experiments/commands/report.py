"""`binpick report`: tables and plots from run folders (experiments.report, experiments.readme_tables)."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.cli_options import out_path
from binpick.sim.errors import ConfigError

NAME = "report"
HELP = "S0-style tables (Markdown + CSV) and a Pareto plot from run folders"


def add_arguments(p) -> None:
    p.add_argument("dirs", type=Path, nargs="+", help="folders of `binpick trials` and `binpick eval` runs (or of a "
                   "`binpick sweep`, for --table sweep and --ship)")
    out_path(p, "report folder (report.md, CSVs, plots)")
    p.add_argument("--table", default=None,
                   help="print one README table: scenes, runs, proposers, pairs, light, bits, detection, threshold, "
                   "sweep (success, proposer x condition per scene, of one sweep folder)")
    p.add_argument("--by", default=None, choices=["light"], help="print success by a drawn value (= --table light)")
    p.add_argument("--before", type=Path, default=None, help="--table scenes: closed_loop.csv of an earlier report")
    p.add_argument("--ship", type=Path, default=None, metavar="DEST",
                   help="copy the runs' records (config, summary or metrics, rows gzip-compressed) into DEST/NAME; a "
                   "sweep folder: its tables and every cell; a seed study (binpick seeds): its tables, each run's log "
                   "and each evaluation's metrics, no weights")


def run(args) -> int:
    missing = [str(d) for d in args.dirs if not d.is_dir()]
    if missing:
        raise ConfigError(f"not a run folder: {', '.join(missing)}")
    if args.ship is not None:
        from binpick.experiments.results import ship_run
        from binpick.experiments.seed_study import ship_study
        from binpick.experiments.sweep import ship_sweep

        for d in args.dirs:
            if (d / "sweep.json").is_file() or (d / "cells").is_dir():  # a sweep, finished or its cells begun
                print(ship_sweep(d, args.ship))
            elif (d / "seeds.json").is_file() or (d / "train").is_dir():  # a seed study
                print(ship_study(d, args.ship))
            else:
                print(ship_run(d, args.ship))
        return 0
    if args.table or args.by:
        from binpick.experiments.readme_tables import readme_table

        print(readme_table(args.dirs, args.table or args.by, args.before), end="")
        return 0
    if args.out is None:
        raise ConfigError("report needs --out FOLDER (or --table NAME, --by light, --ship DEST)")
    from binpick.experiments.report import write_report

    before = _file_stamps(args.out)
    print(write_report(args.dirs, args.out))
    written = sorted(name for name, stamp in _file_stamps(args.out).items() if before.get(name) != stamp)
    print(f"report in {args.out}/ ({', '.join(written)})")
    return 0


def _file_stamps(folder: Path) -> dict[str, int]:
    """{file name: modification time, ns} of the files in `folder` (none where it does not exist yet)."""
    return {p.name: p.stat().st_mtime_ns for p in folder.iterdir() if p.is_file()} if folder.is_dir() else {}
