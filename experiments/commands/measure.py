"""`binpick measure`: the classical estimators against ground truth (experiments.measure.MEASURES)."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.cli_options import Number, add_seed, out_path
from binpick.experiments.limits import MAX_MEASURE
from binpick.sim.errors import ConfigError

NAME = "measure"
HELP = "measure the classical estimators against ground truth (JSON)"


def add_arguments(p) -> None:
    p.add_argument("what", help="angles, depth-repair, segmentation or anchors (S4 Table 1, needs --data)")
    p.add_argument("--data", type=Path, default=None, help="anchors: the dataset whose rectangles are matched")
    out_path(p, "JSON file to write (default: print only)")
    add_seed(p, "seed")
    p.add_argument("--repeats", type=Number(1, MAX_MEASURE), default=30, help="angles: repeats per angle")
    p.add_argument("--frames", type=Number(1, MAX_MEASURE), default=10, help="depth-repair, segmentation: frames")


def run(args) -> int:
    import json

    from binpick.experiments.measure import MEASURES
    from binpick.sim.files import write_text_atomic

    if args.what not in MEASURES:
        raise ConfigError(f"unknown measurement {args.what!r}; valid: {', '.join(MEASURES)}")
    kwargs = {"repeats": args.repeats} if args.what == "angles" else {"frames": args.frames}
    if args.what == "anchors":
        kwargs["data"] = args.data
    text = json.dumps(MEASURES[args.what](seed=args.seed, **kwargs), indent=2)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(args.out, text + "\n")
    print(text)
    return 0
