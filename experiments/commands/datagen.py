"""`binpick datagen`: a labeled synthetic dataset (experiments.datagen.generate)."""

from __future__ import annotations

from binpick.experiments.cli_options import (
    Number,
    add_backend,
    add_resume,
    add_scene,
    add_seed,
    add_workers,
    backend_of,
    out_path,
    scene_config_of,
)
from binpick.experiments.limits import MAX_FRAMES, MAX_SEQUENCE_LENGTH
from binpick.sim.errors import ConfigError

NAME = "datagen"
HELP = "generate a labeled synthetic dataset (COCO, YOLO, Cornell labels)"


def add_arguments(p) -> None:
    add_scene(p)
    p.add_argument("--frames", type=Number(1, MAX_FRAMES), default=100, help="number of frames")
    add_seed(p, "dataset seed")
    out_path(p, "dataset folder (new, or one to --resume)", required=True)
    add_workers(p)
    add_backend(p)
    p.add_argument("--splits", default="7:1:2", help="train:val:test weights per sequence (default 7:1:2)")
    p.add_argument("--split-mode", default="sequence", help="sequence (default) or object (disjoint part types)")
    p.add_argument("--sequence-length", type=Number(1, MAX_SEQUENCE_LENGTH), default=1,
                   help="consecutive frames per scene, 30 Hz")
    p.add_argument("--float-depth", action="store_true", help="also store float32 depth (.npy)")
    add_resume(p, "dataset")


def run(args) -> int:
    from binpick.experiments.datagen import DatagenSpec, generate

    try:
        ratios = tuple(int(x) for x in args.splits.split(":"))
    except ValueError:
        raise ConfigError(f"--splits expects three integers like 7:1:2, got {args.splits!r}") from None
    spec = DatagenSpec(scene=args.scene, scene_config=scene_config_of(args), frames=args.frames, seed=args.seed,
                       sequence_length=args.sequence_length, split_ratios=ratios, split_mode=args.split_mode,
                       float_depth=args.float_depth)
    report = generate(spec, args.out, workers=args.workers, resume=args.resume, progress=not args.no_progress,
                      backend=backend_of(args))
    rate = report["frames_per_s"]
    print(f"{report['written']} frames written in {report['seconds']:.1f} s"
          + (f" ({rate:.1f} frames/s, {args.workers} workers)" if rate else ""))
    for split, c in report["splits"].items():
        print(f"  {split}: {c['frames']} frames, {c['annotations']} labeled parts")
    print(f"dataset in {args.out}/ (coco/, yolo/data.yaml, cornell/)")
    return 0
