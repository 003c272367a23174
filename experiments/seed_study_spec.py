"""A seed study's spec: detectors trained by one recipe on the same datasets with several training seeds,
each seed's best weights evaluated on the same held-out test sets (experiments/seed_study.py runs it).

A spec file (TOML; `binpick seeds NAME` takes a shipped one from experiments/seed_studies/):

    data = ["data/bin1000", "data/dense600"]          # training datasets (train splits pooled, val splits validate)
    tests = ["data/bin-test200", "data/dense-test120"]  # held-out test sets (their test splits)
    seeds = [0, 1, 2]
    compare = [["soe-yolov8-n", "yolov8-n"]]           # pairs of variant names: A against B
    [recipe]                                            # `binpick train` options, the same for every run
    epochs = 30
    iters = 60
    batch = 8
    imgsz = 320
    val_frames = 12
    input_size = [416, 416]                             # optional: the network's input, W x H px
    [[variant]]
    name = "yolov8-n"                                   # the model; `model` defaults to the name
    [[variant]]
    name = "soe-yolov8-n w/o fusion"
    model = "soe-yolov8-n"
    soe = { fusion = false }
    [[variant]]
    name = "csam-yolo"
    model = "csam-yolov8-n"
    proposer = "csam-yolo"                              # the proposer that evaluates it, where not the model
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path

from binpick.detector.yolo.train import TrainConfig
from binpick.experiments import results
from binpick.experiments.limits import MAX_SEED
from binpick.sim import files
from binpick.sim.errors import ConfigError

STUDIES = Path(__file__).resolve().parent / "seed_studies"  # the shipped specs (`binpick seeds NAME`)
SPEC_KEYS = ("data", "tests", "seeds", "compare", "recipe", "variant")
RECIPE_KEYS = ("epochs", "iters", "batch", "imgsz", "val_frames", "pairs", "patience", "input_size")
MAX_SEEDS = 20


def slug(text: str) -> str:
    """A variant's folder name."""
    return re.sub(r"[^A-Za-z0-9._=-]+", "_", text).strip("_") or "_"


@dataclass(frozen=True)
class Variant:
    """A detector of the study: its name in the tables, the `--model` it trains, its `--soe-set` options and
    the proposer that evaluates its weights (None: the one named as the model)."""

    name: str
    model: str
    soe: dict = field(default_factory=dict)
    proposer: str | None = None

    @property
    def proposer_name(self) -> str:
        return self.proposer or self.model

    @property
    def slug(self) -> str:
        return slug(self.name)


@dataclass(frozen=True, kw_only=True)
class SeedStudySpec:
    """data: training dataset folders.  tests: held-out test dataset folders (their test splits).  seeds:
    training seeds, every variant trained with each.  variants: the detectors.  recipe: `binpick train`
    options (epochs, iters, batch, imgsz (crop, px), val_frames, pairs, patience, input_size ([W, H] px the
    frames are resized to before the network)).  compare: (A, B)
    variant names, A's metrics against B's.  Validated at construction: every run's training config."""

    data: tuple[str, ...]
    tests: tuple[str, ...]
    seeds: tuple[int, ...]
    variants: tuple[Variant, ...]
    recipe: dict = field(default_factory=dict)
    compare: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        for what, values in (("data", self.data), ("tests", self.tests), ("seeds", self.seeds),
                             ("variants", self.variants)):
            if not values:
                raise ConfigError(f"seed study {what}: give at least one")
        if len(self.seeds) > MAX_SEEDS or any(not isinstance(s, int) or isinstance(s, bool) or not 0 <= s <= MAX_SEED
                                              for s in self.seeds) or len(set(self.seeds)) != len(self.seeds):
            raise ConfigError(f"seed study seeds: 1-{MAX_SEEDS} different integers in 0-{MAX_SEED}, got "
                              f"{list(self.seeds)}")
        for what, names in (("variant", [v.name for v in self.variants]), ("variant folder", [v.slug for v in
                                                                                             self.variants]),
                            ("test set folder", [Path(t).name for t in self.tests])):
            twice = sorted({n for n in names if names.count(n) > 1})
            if twice:
                raise ConfigError(f"seed study: {what} {twice[0]!r} given twice")
        unknown = sorted(set(self.recipe) - set(RECIPE_KEYS))
        if unknown:
            raise ConfigError(f"seed study recipe: unknown option {unknown[0]!r}; valid: {', '.join(RECIPE_KEYS)}")
        names = {v.name for v in self.variants}
        for pair in self.compare:
            if len(pair) != 2 or pair[0] == pair[1] or not set(pair) <= names:
                raise ConfigError(f"seed study compare: {list(pair)} must name two of the variants "
                                  f"({', '.join(sorted(names))})")
        from binpick.detector.proposer import check_proposer

        for variant in self.variants:
            self.train_config(variant, self.seeds[0], Path("."))  # every run is a valid training
            try:
                check_proposer(variant.proposer_name, {"weights": "best.pt"})  # and is evaluated by a proposer
            except ConfigError as e:
                raise ConfigError(f"seed study variant {variant.name!r}: {e}") from None

    def train_config(self, variant: Variant, seed: int, out: Path) -> TrainConfig:
        """The training config of one variant and seed in the study folder `out`."""
        r = self.recipe
        try:
            return TrainConfig(model=variant.model, data=self.data, out=str(self.run_dir(out, variant, seed)),
                               soe=dict(variant.soe), seed=seed, crop=r.get("imgsz", 320),
                               **{k: r[k] for k in RECIPE_KEYS if k in r and k != "imgsz"})
        except ConfigError as e:
            raise ConfigError(f"seed study variant {variant.name!r}: {e}") from None

    @staticmethod
    def run_dir(out: Path, variant: Variant, seed: int) -> Path:
        return out / "train" / variant.slug / f"seed{seed}"

    @staticmethod
    def eval_dir(out: Path, variant: Variant, seed: int, test: str) -> Path:
        return out / "eval" / variant.slug / f"seed{seed}" / Path(test).name

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["compare"] = [list(p) for p in self.compare]
        for v in d["variants"]:  # studies recorded before the key existed keep resuming
            if v["proposer"] is None:
                del v["proposer"]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> SeedStudySpec:
        """The spec a study folder's config.json records (to_dict read back)."""
        try:
            return cls(data=tuple(d["data"]), tests=tuple(d["tests"]), seeds=tuple(d["seeds"]),
                       variants=tuple(Variant(v["name"], v["model"], v.get("soe", {}), v.get("proposer"))
                                     for v in d["variants"]),
                       recipe=d.get("recipe", {}), compare=tuple(tuple(p) for p in d.get("compare", ())))
        except (KeyError, TypeError) as e:
            raise ConfigError(f"not a seed study's config ({e})") from None


def spec_path(text: str) -> Path:
    """A spec argument: a file, or the name of a shipped spec (experiments/seed_studies/NAME.toml)."""
    return results.spec_file(text, STUDIES, "seed study spec")


def read_spec(path: Path) -> SeedStudySpec:
    """A seed study spec file (TOML; the module docstring shows one); errors name the file and the key."""
    where = f"seed study spec {path}"
    data = files.parse_toml(files.read_input(path, where), where)
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r}; valid: {', '.join(SPEC_KEYS)}")
    for key in ("data", "tests"):
        if not isinstance(data.get(key), list) or not all(isinstance(x, str) for x in data[key]):
            raise ConfigError(f"{where}: {key} must be a list of dataset folders")
    variants = []
    for k, v in enumerate(data.get("variant", [])):
        if not isinstance(v, dict) or set(v) - {"name", "model", "soe", "proposer"} \
                or not isinstance(v.get("name"), str) or not isinstance(v.get("soe", {}), dict):
            raise ConfigError(f"{where}: variant {k + 1}: give name = \"...\", and model = \"...\", "
                              "soe = { OPTION = VALUE } and proposer = \"...\" where they differ from the name")
        variants.append(Variant(v["name"], v.get("model", v["name"]), dict(v.get("soe", {})), v.get("proposer")))
    compare = data.get("compare", [])
    if not isinstance(compare, list) or not all(isinstance(p, list) for p in compare):
        raise ConfigError(f"{where}: compare must be a list of [A, B] variant names")
    try:
        return SeedStudySpec(data=tuple(data["data"]), tests=tuple(data["tests"]),
                             seeds=tuple(data.get("seeds", [0, 1, 2])), variants=tuple(variants),
                             recipe=dict(data.get("recipe", {})), compare=tuple(tuple(p) for p in compare))
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None


def read_study_spec(out: Path) -> SeedStudySpec:
    """The spec a study folder (as run or as shipped) was run with, from its config.json."""
    return SeedStudySpec.from_dict(files.read_json(out / "config.json", "a seed study's config"))
