"""The one interface every grasp proposer implements, and the registry of proposers."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from binpick.detector.candidates import TOOLS, GraspCandidate
from binpick.detector.plugins import entry_point_proposers, is_target, load_target
from binpick.sim.errors import ConfigError
from binpick.sim.observation import Observation, Truth, sealed


class Proposer(Protocol):
    """What binpick asks of a grasp proposer (docs/proposer-api.md).

    propose(observation) -> GraspCandidates; the harness ranks them by score, highest first, and executes
    the first.  reset(seed), optional, is called once after every scene reset, before the first propose(),
    with a seed of the proposer's own stream (derived from the trial seed; it tells nothing about the
    scene).  Optional attributes: `name` (how messages name it), `tools` (the tools its grasps are for,
    default both of TOOLS; a scene with another tool is refused), `privileged = True` (the ground-truth
    oracle only: it is called propose(observation, truth) instead).
    """

    def propose(self, observation: Observation) -> list[GraspCandidate]: ...


def is_privileged(proposer) -> bool:
    return bool(getattr(proposer, "privileged", False))


def declares_privileged(name: str) -> bool:
    """Whether a proposer's factory declares it privileged (the oracle), without building it."""
    return bool(getattr(_lookup(name)[1], "privileged", False))


def reset_for_trial(proposer, trial_seed: int) -> None:
    """Tell a proposer a new scene begins (its reset() is optional), with a seed of its own stream."""
    if callable(getattr(proposer, "reset", None)):
        proposer.reset(proposer_seed(trial_seed))


def check_tool(proposer, name: str, tool: str) -> None:
    """That the proposer's grasps are for the scene's tool (its `tools`, default all of TOOLS)."""
    tools = getattr(proposer, "tools", TOOLS)
    if tool not in tools:
        raise ConfigError(f"proposer {name} proposes grasps for {', '.join(tools)}; this scene's tool is {tool}")


def proposer_seed(trial_seed: int) -> int:
    """The seed a proposer's reset() gets for a trial: its own stream, not the scene's seed."""
    return int(np.random.SeedSequence([trial_seed, 7]).generate_state(1)[0])


def propose(proposer, observation: Observation, truth: Truth) -> list[GraspCandidate]:
    """Ask a proposer: a privileged one gets the truth, any other only the observation, with the scene
    sealed meanwhile (reaching for it raises TruthAccessError naming the proposer).  Returns its candidates
    ranked by score, highest first (ties keep the proposer's order); the first is the one executed."""
    name = getattr(proposer, "name", type(proposer).__name__)
    if is_privileged(proposer):
        candidates = proposer.propose(observation, truth)
    else:
        with sealed(truth.scene, name):
            candidates = proposer.propose(observation)
    if not isinstance(candidates, (list, tuple)) or not all(isinstance(c, GraspCandidate) for c in candidates):
        raise ConfigError(f"proposer {name}: propose() returned {type(candidates).__name__}, not a list of "
                          "binpick.detector.candidates.GraspCandidate (docs/proposer-api.md)")
    return sorted(candidates, key=lambda c: -c.score)


@dataclass(frozen=True)
class _Registered:
    """A registered proposer: its factory ("MODULE:FACTORY", imported when first needed), the options its
    name fixes, the defaults it brings (a user's options may change those) and where it comes from."""

    target: str
    fixed: dict = field(default_factory=dict)
    defaults: dict = field(default_factory=dict)
    origin: str = "built-in"

    def options(self, kwargs: dict) -> dict:
        taken = sorted(set(kwargs) & set(self.fixed))
        if taken:
            raise ConfigError(f"proposer option {taken[0]} is fixed by the proposer's name")
        return {**self.fixed, **self.defaults, **kwargs}


def _yolo(model: str, name: str | None = None, **defaults) -> _Registered:
    """A YOLO-family proposer of one model; `name`: the proposer's name where it differs."""
    return _Registered("binpick.detector.yolo.proposer:YOLOProposer", {"model": model, "name": name}, defaults)


PROPOSERS: dict[str, _Registered | Callable[..., Proposer]] = {
    "oracle": _Registered("binpick.detector.oracle:OracleProposer"),
    "classical": _Registered("binpick.detector.classical_proposer:ClassicalProposer"),
    **{name: _yolo(name) for name in ("yolov8-n", "yolov8-p2-n", "soe-yolov8-n")},
    "csam-yolo": _yolo("csam-yolov8-n", "csam-yolo"),  # S3
    "yolox-shrink": _yolo("yolox-shrink-n", "yolox-shrink", grasp="aspect"),  # S1
    "yolox": _yolo("yolox-n", "yolox", grasp="aspect"),  # S1's baseline: YOLOX's decode
    "bag-suction": _yolo("yolov8-n", "bag-suction", grasp="suction"),  # S2
    "msgd": _Registered("binpick.detector.msgd.proposer:MSGDProposer"),  # S4
}
"""The built-in proposers by name (a plain callable registered here is its own factory)."""


def available() -> dict[str, _Registered]:
    """Every proposer a name reaches: the built-in ones, then those installed packages register in the
    `binpick.proposers` entry-point group (a built-in name wins)."""
    found = {name: r if isinstance(r, _Registered) else _Registered(f"{r.__module__}:{r.__qualname__}")
             for name, r in PROPOSERS.items()}
    for name, plugin in entry_point_proposers().items():
        found.setdefault(name, _Registered(plugin.target, origin=f"entry point of {plugin.distribution}"))
    return found


def options_of(name: str) -> dict[str, object]:
    """The options a proposer takes (keyword -> default, `inspect.Parameter.empty` where required), without
    the ones its name fixes; empty where the factory's signature cannot be read."""
    registered, factory = _lookup(name)
    try:
        parameters = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return {}
    return {p.name: registered.defaults.get(p.name, p.default) for p in parameters
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name not in registered.fixed}


def _lookup(name: str) -> tuple[_Registered, Callable[..., Proposer]]:
    """(registration, factory) of a proposer name or MODULE:FACTORY path; the error names the valid names."""
    if not isinstance(name, str) or not name:
        raise ConfigError(f"proposer name must be a non-empty string, got {name!r}")
    if name in PROPOSERS and not isinstance(PROPOSERS[name], _Registered):
        return _Registered(name), PROPOSERS[name]
    registered = _Registered(name, origin="plugin path") if is_target(name) else available().get(name)
    if registered is None:
        raise ConfigError(f"unknown proposer {name!r}; valid: {', '.join(available())}, or a plugin's "
                          "MODULE:FACTORY")
    where = f"proposer {name!r}" + (f" ({registered.target})" if registered.target != name else "")
    return registered, load_target(registered.target, where)


def check_proposer(name: str, kwargs: dict) -> tuple[Callable[..., Proposer], dict]:
    """That `name` is a proposer (built-in, installed or MODULE:FACTORY) that takes these options, without
    building it (no weights are loaded; a plugin's module is imported); the error names the valid names or
    options.  The values are checked when the proposer is built.  Returns (factory, its keyword arguments:
    the options with those the name fixes and the defaults it brings)."""
    if "privileged" in kwargs:
        raise ConfigError("privileged is not a proposer option: only the oracle receives ground truth, and it "
                          "declares so itself")
    registered, factory = _lookup(name)
    options = registered.options(kwargs)
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):  # a callable without a signature Python can read: checked when built
        return factory, options
    try:
        signature.bind(**options)
    except TypeError:
        valid = list(options_of(name))
        unknown = sorted(set(kwargs) - set(signature.parameters))
        raise ConfigError(f"proposer {name} has no option {unknown[0] if unknown else sorted(kwargs)!r}; valid: "
                          f"{', '.join(valid) or 'none'}") from None
    return factory, options


def describe(proposer: Proposer) -> dict:
    """How a report names a proposer: its label (a learned model's variant and the modules it
    lacks), the network's backend and, for trained models, the training recipe of its weights and the weights
    file's SHA-256 (hex; "-" for a proposer without weights)."""
    name = getattr(proposer, "name", type(proposer).__name__)
    return {"proposer_label": getattr(proposer, "label", name),
            "proposer_backend": getattr(proposer, "backend", "-"), "proposer_recipe": getattr(proposer, "recipe", "-"),
            "proposer_weights": getattr(proposer, "weights_sha256", "-")}


def make_proposer(name: str, **options) -> Proposer:
    """Build any proposer by name: a built-in one, one an installed package registers, or a plugin's
    MODULE:FACTORY (so a plugin may wrap a built-in proposer).  options: the proposer's keyword arguments.
    The error names the valid names or options, or what the built object lacks."""
    factory, arguments = check_proposer(name, options)
    proposer = factory(**arguments)
    if not callable(getattr(proposer, "propose", None)):
        raise ConfigError(f"proposer {name!r}: its factory returned a {type(proposer).__name__}, which has no "
                          "propose() method (docs/proposer-api.md)")
    tools = getattr(proposer, "tools", TOOLS)
    if not tools or any(t not in TOOLS for t in tools):
        raise ConfigError(f"proposer {name!r}: tools must name some of {', '.join(TOOLS)}, got {tools!r}")
    return proposer
