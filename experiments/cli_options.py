"""What the `binpick` commands share: the numeric option type (bounds checked while parsing), the options
several commands take (defined once here), and the parsing of NAME=VALUE options."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from binpick.sim.errors import ConfigError


class Number:
    """argparse type of every numeric option: an int (or a float) within [low, high], checked while parsing,
    before any work; the error names the option (argparse adds it) and the valid range."""

    def __init__(self, low, high, kind=int) -> None:
        self.low, self.high, self.kind = low, high, kind
        self.valid = f"an integer {low}-{high:,}" if kind is int else f"a number in [{low}, {high}]"

    def __call__(self, text: str):
        try:
            value = self.kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expects {self.valid}, got {text!r}") from None
        if not self.low <= value <= self.high:  # NaN fails too
            raise argparse.ArgumentTypeError(f"must be {self.valid}, got {text}")
        return value


class SceneArg(str):
    """A --scene value: the scene id, carrying the config of the scene file where it named one."""

    config = None


def scene_arg(text: str) -> SceneArg:
    """--scene ID or --scene FILE.toml (read here: a bad file is one line naming it and the key)."""
    from binpick.sim.scene_file import is_scene_file, read_scene_file

    if not is_scene_file(text):
        return SceneArg(text)  # a registered id, checked where the scene is built (the error names the valid)
    try:
        scene_id, config = read_scene_file(Path(text))
    except ConfigError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    arg = SceneArg(scene_id)
    arg.config = config
    return arg


def add_scene(p: argparse.ArgumentParser, with_set: bool = True) -> None:
    """--scene ID or FILE.toml, and --set NAME=VALUE (repeatable)."""
    from binpick.sim.config import SCENES

    p.add_argument("--scene", type=scene_arg, default="bin-v0",
                   help=f"scene id ({', '.join(SCENES)}) or a scene file (FILE.toml; binpick scene show ID writes one)")
    if with_set:
        p.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE",
                       help="scene option, e.g. parts=8 or light=0.6 (repeatable)")
        add_parts_files(p)


def part_files_of(args) -> tuple[str, ...]:
    """The --parts files, as absolute paths (worker processes and recorded configs name them so)."""
    return tuple(str(Path(f).resolve()) for f in getattr(args, "part_files", []))


def add_parts_files(p: argparse.ArgumentParser) -> None:
    p.add_argument("--parts", dest="part_files", action="append", default=[], type=Path, metavar="FILE",
                   help="parts file (TOML: mesh and standard parts) whose types --set part_types=... may name "
                        "(repeatable; sim/part_files.py)")


def add_seed(p: argparse.ArgumentParser, help: str, default: int = 0) -> None:
    from binpick.experiments.limits import MAX_SEED

    p.add_argument("--seed", type=Number(0, MAX_SEED), default=default, help=help)


def add_workers(p: argparse.ArgumentParser, low: int = 1, default: int = 1) -> None:
    """--workers: at most 4 per CPU core and MAX_WORKERS."""
    from binpick.experiments.limits import MAX_WORKERS

    p.add_argument("--workers", type=Number(low, min(MAX_WORKERS, 4 * (os.cpu_count() or 1))), default=default,
                   help="parallel worker processes")


def add_backend(p: argparse.ArgumentParser) -> None:
    """--backend local|ray and --address (Ray: auto or HOST:PORT; none starts a Ray on this machine)."""
    p.add_argument("--backend", default="local", help="where the --workers run: local (processes of this machine) "
                   "or ray (Ray actors; binpick[ray])")
    p.add_argument("--address", default=None, help="--backend ray: a running cluster, auto or HOST:PORT (default: "
                   "start a Ray on this machine, on its loopback address)")


def backend_of(args):
    from binpick.experiments.workers import Backend

    return Backend(args.backend, args.address)


def add_proposer(p: argparse.ArgumentParser) -> None:
    """--proposer NAME and --proposer-set NAME=VALUE (repeatable)."""
    from binpick.detector.proposer import PROPOSERS

    p.add_argument("--proposer", default="oracle", help=f"grasp proposer: {', '.join(PROPOSERS)}, a name an "
                   "installed plugin registers (binpick proposers lists them) or MODULE:FACTORY")
    p.add_argument("--proposer-set", dest="proposer_sets", action="append", default=[], metavar="NAME=VALUE",
                   help="proposer option, e.g. noise_px=2 for the oracle (repeatable)")


def add_resume(p: argparse.ArgumentParser, what: str, progress: bool = True) -> None:
    p.add_argument("--resume", action="store_true", help=f"continue the {what} already in --out")
    if progress:
        p.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_device(p: argparse.ArgumentParser) -> None:
    p.add_argument("--device", default="cpu", help="where the networks train: cpu (default), cuda or cuda:N; "
                   "batches are drawn on the CPU alike, so a seed sees the same data on either")


def out_path(p: argparse.ArgumentParser, help: str, default: Path | None = None, required: bool = False) -> None:
    p.add_argument("--out", type=Path, default=default, required=required, help=help)


def pairs(items: list[str], what: str) -> dict[str, str]:
    """NAME=VALUE strings as a dict; a malformed one is a ValueError naming the option `what`."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ConfigError(f"{what} expects name=value, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def scene_config_of(args):
    """The SceneConfig of --scene (a registered id or a scene file) with the --set overrides applied."""
    from binpick.sim.config import scene_config
    from binpick.sim.overrides import apply_overrides

    base = args.scene.config if getattr(args.scene, "config", None) is not None else scene_config(args.scene)
    files = part_files_of(args)
    if files:  # loaded first: --set part_types may name their types
        base = base.replace(part_files=(*base.part_files, *(f for f in files if f not in base.part_files)))
    return apply_overrides(base, pairs(args.sets, "--set"))


def _number(text: str) -> int | float:
    """An int where the text is one, else a float (ValueError where it is neither)."""
    return int(text) if text.lstrip("-").isdigit() else float(text)


def proposer_args(args) -> dict:
    """--proposer-set name=value pairs, numbers converted."""
    out = {}
    for k, v in pairs(args.proposer_sets, "--proposer-set").items():
        try:
            out[k] = _number(v)
        except ValueError:
            out[k] = v
    return out


def bool_or_number(name: str, value: str, flag: str) -> bool | int | float:
    if value.lower() in ("true", "false"):
        return value.lower() == "true"
    try:
        return _number(value)
    except ValueError:
        raise ConfigError(f"{flag} {name} expects true, false or a number, got {value!r}") from None
