"""A sweep's spec: scenes x proposers x conditions, every cell an ordinary trial run on the same trial seeds
(experiments/sweep.py runs it).

A condition is a set of scene options (`--set` names and values); the grid is either the cartesian product
of `grid` values or a list of named conditions.  A spec file (TOML; `binpick sweep NAME` takes a shipped one
from experiments/sweeps/):

    scenes = ["bin-dense-v0", "conveyor-v0"]
    proposers = ["oracle", "classical", "yolov8-n"]
    trials = 200
    seed = 0
    [grid]                     # the cartesian product of these values ...
    light = [1.0, 0.6]
    "sensor.blur_px" = [0, 5]
    # ... or a list of named conditions instead of [grid]:
    # [[condition]]
    # name = "light 40%"
    # set = { light = 0.4 }
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from dataclasses import dataclass, field
from pathlib import Path

from binpick.experiments import results
from binpick.experiments.limits import MAX_TRIALS
from binpick.experiments.trials import TrialSpec
from binpick.sim import files
from binpick.sim.config import scene_config
from binpick.sim.errors import ConfigError
from binpick.sim.overrides import apply_overrides

SWEEPS = Path(__file__).resolve().parent / "sweeps"  # the shipped specs (`binpick sweep NAME`)
SPEC_KEYS = ("scenes", "proposers", "trials", "seed", "grid", "condition", "proposer_options")
NORMAL = "normal"
MAX_CELLS = 10_000


@dataclass(frozen=True)
class Condition:
    """A named set of scene options (`--set` NAME -> VALUE text)."""

    name: str
    sets: dict = field(default_factory=dict)

    @property
    def slug(self) -> str:
        return _slug(self.name)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=-]+", "_", text).strip("_") or "_"


def _text(value) -> str:
    """A spec value as `--set` takes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return ",".join(_text(v) for v in value)
    return str(value)


def grid_conditions(grid: dict[str, list]) -> tuple[Condition, ...]:
    """The cartesian product of the grid's values, each a condition named `KEY=VALUE KEY=VALUE`."""
    if not grid:
        return (Condition(NORMAL),)
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"sweep grid {key}: give a non-empty list of values, got {values!r}")
    keys = list(grid)
    out = []
    for combo in itertools.product(*(grid[k] for k in keys)):
        sets = {k: _text(v) for k, v in zip(keys, combo, strict=True)}
        out.append(Condition(" ".join(f"{k}={v}" for k, v in sets.items()), sets))
    return tuple(out)


@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """scenes, proposers: what the grid crosses.  conditions: the scene-option sets.  trials, seed: every
    cell's (the same trial seeds).  proposer_options: NAME -> options of that proposer.  part_files: parts
    files the scenes load.  Validated at construction: every cell's scene config and proposer."""

    scenes: tuple[str, ...]
    proposers: tuple[str, ...]
    conditions: tuple[Condition, ...] = (Condition(NORMAL),)
    trials: int = 100
    seed: int = 0
    proposer_options: dict = field(default_factory=dict)
    part_files: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for what, values in (("scenes", self.scenes), ("proposers", self.proposers), ("conditions", self.conditions)):
            if not values:
                raise ConfigError(f"sweep {what}: the grid needs at least one")
            names = [c.name for c in values] if what == "conditions" else list(values)
            if len(set(names)) != len(names):
                raise ConfigError(f"sweep {what}: {sorted(n for n in names if names.count(n) > 1)[0]!r} given twice")
        slugs = [_slug(p) for p in self.proposers] + [c.slug for c in self.conditions]
        if len(set(slugs)) != len(slugs):
            raise ConfigError("sweep: two proposers or conditions have the same folder name; rename one")
        results.check_count(self.trials, "trials", 1, MAX_TRIALS)
        results.check_seed(self.seed)
        unknown = sorted(set(self.proposer_options) - set(self.proposers))
        if unknown:
            raise ConfigError(f"sweep proposer_options: {unknown[0]!r} is not one of the sweep's proposers")
        cells = len(self.scenes) * len(self.proposers) * len(self.conditions)
        if cells > MAX_CELLS:
            raise ConfigError(f"sweep: {cells} cells; at most {MAX_CELLS}")
        for scene, proposer, condition in itertools.product(self.scenes, self.proposers, self.conditions):
            self.trial_spec(scene, proposer, condition)  # every cell is a valid run

    def trial_spec(self, scene: str, proposer: str, condition: Condition) -> TrialSpec:
        config = scene_config(scene)
        if self.part_files:
            config = config.replace(part_files=(*config.part_files, *self.part_files))
        try:
            config = apply_overrides(config, condition.sets)
        except ConfigError as e:
            raise ConfigError(f"sweep condition {condition.name!r} on {scene}: {e}") from None
        return TrialSpec(scene=scene, scene_config=config, proposer=proposer,
                         proposer_args=dict(self.proposer_options.get(proposer, {})), seed=self.seed)

    def cells(self, out: Path) -> list[tuple[str, str, Condition, TrialSpec, Path]]:
        """(scene, proposer, condition, trial spec, run folder) of every cell, in run order."""
        return [(s, p, c, self.trial_spec(s, p, c), out / "cells" / s / _slug(p) / c.slug)
                for s, p, c in itertools.product(self.scenes, self.proposers, self.conditions)]

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["conditions"] = [{"name": c.name, "set": c.sets} for c in self.conditions]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> SweepSpec:
        """The spec a sweep folder's config.json records (to_dict read back)."""
        try:
            return cls(**{**d, "scenes": tuple(d["scenes"]), "proposers": tuple(d["proposers"]),
                          "part_files": tuple(d.get("part_files", ())),
                          "conditions": tuple(Condition(c["name"], c["set"]) for c in d["conditions"])})
        except (KeyError, TypeError) as e:
            raise ConfigError(f"not a sweep's config ({e})") from None


def spec_path(text: str) -> Path:
    """A spec argument: a file, or the name of a shipped spec (experiments/sweeps/NAME.toml)."""
    return results.spec_file(text, SWEEPS, "sweep spec")


def read_spec(path: Path) -> SweepSpec:
    """A sweep spec file (TOML; the module docstring shows one); errors name the file and the key."""
    data = files.parse_toml(files.read_input(path, f"sweep spec {path}"), f"sweep spec {path}")
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise ConfigError(f"sweep spec {path}: unknown key {unknown[0]!r}; valid: {', '.join(SPEC_KEYS)}")
    if "grid" in data and "condition" in data:
        raise ConfigError(f"sweep spec {path}: give either [grid] or [[condition]] tables, not both")
    for key in ("scenes", "proposers"):
        if not isinstance(data.get(key), list) or not all(isinstance(x, str) for x in data[key]):
            raise ConfigError(f"sweep spec {path}: {key} must be a list of names")
    try:
        if "condition" in data:
            conditions = []
            for k, c in enumerate(data["condition"]):
                if not isinstance(c, dict) or set(c) - {"name", "set"} or not isinstance(c.get("name"), str):
                    raise ConfigError(f"condition {k + 1}: give name = \"...\" and set = {{ OPTION = VALUE }}")
                conditions.append(Condition(c["name"], {key: _text(v) for key, v in c.get("set", {}).items()}))
            conditions = tuple(conditions)
        else:
            conditions = grid_conditions(data.get("grid", {}))
        return SweepSpec(scenes=tuple(data["scenes"]), proposers=tuple(data["proposers"]), conditions=conditions,
                         trials=data.get("trials", 100), seed=data.get("seed", 0),
                         proposer_options=data.get("proposer_options", {}))
    except ConfigError as e:
        raise ConfigError(f"sweep spec {path}: {e}") from None


def read_sweep_spec(out: Path) -> SweepSpec:
    """The spec a sweep folder (as run or as shipped) was run with, from its config.json."""
    return SweepSpec.from_dict(files.read_json(out / "config.json", "a sweep's config"))
