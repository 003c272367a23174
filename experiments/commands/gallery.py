"""`binpick gallery`: one PNG of every scene (experiments.pictures.scene_gallery)."""

from __future__ import annotations

from pathlib import Path

from binpick.experiments.cli_options import add_seed, out_path
from binpick.sim.errors import ConfigError

NAME = "gallery"
HELP = "write one PNG: RGB, depth and a view of every scene"


def add_arguments(p) -> None:
    from binpick.sim.config import SCENES

    out_path(p, "PNG to write", default=Path("docs/gallery.png"))
    add_seed(p, "scene seed", default=1)
    p.add_argument("--scenes", default=",".join(SCENES), help="comma-separated scene ids (default: all)")


def run(args) -> int:
    from binpick.experiments.pictures import scene_gallery, write_png
    from binpick.sim.config import scene_config

    ids = [s for s in args.scenes.split(",") if s]
    if not ids:
        raise ConfigError("--scenes names no scene; give comma-separated scene ids or leave it out for all")
    if args.out.suffix.lower() != ".png":
        raise ConfigError(f"--out must be a .png file, got {args.out}")
    for scene_id in ids:
        scene_config(scene_id)  # unknown ids: one clear line
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_png(args.out, scene_gallery(ids, args.seed))
    print(f"wrote {args.out}")
    return 0
