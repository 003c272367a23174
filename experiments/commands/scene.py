"""`binpick scene show ID|FILE`: a scene as a scene file (TOML), to copy, edit and run with --scene FILE."""

from __future__ import annotations

from binpick.experiments.cli_options import add_parts_files, scene_arg, scene_config_of

NAME = "scene"
HELP = "print a registered scene (or a scene file, completed) as a scene file"


def add_arguments(p) -> None:
    sub = p.add_subparsers(dest="scene_command", required=True, parser_class=type(p))
    show = sub.add_parser("show", help=HELP, description=HELP, formatter_class=p.formatter_class)
    show.add_argument("scene", type=scene_arg, metavar="ID|FILE", help="a registered scene id or a FILE.toml")
    show.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE",
                      help="scene option applied before printing, e.g. parts=8 (repeatable)")
    add_parts_files(show)


def run(args) -> int:
    from binpick.sim.scene_file import to_toml

    print(to_toml(str(args.scene), scene_config_of(args)), end="")
    return 0
