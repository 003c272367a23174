"""The one interface every grasp proposer implements, and the registry of proposers."""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from detector.candidates import GraspCandidate
from sim.errors import ConfigError
from sim.observation import Observation, Truth, sealed


class Proposer(Protocol):
    """propose(observation) -> candidates sorted by score, best first (docs/DESIGN.md: the data flow).

    reset(seed) is called once after every scene reset, before the first propose(), with a seed of the
    proposer's own stream (derived from the trial seed; it tells nothing about the scene); proposers
    that draw nothing at random ignore it.  A proposer sees only the Observation; one that declares
    `privileged = True` (the ground-truth oracle) is called propose(observation, truth) instead.
    """

    name: str

    def reset(self, seed: int) -> None: ...

    def propose(self, observation: Observation) -> list[GraspCandidate]: ...


def is_privileged(proposer) -> bool:
    return bool(getattr(proposer, "privileged", False))


def proposer_seed(trial_seed: int) -> int:
    """The seed a proposer's reset() gets for a trial: its own stream, not the scene's seed."""
    return int(np.random.SeedSequence([trial_seed, 7]).generate_state(1)[0])


def propose(proposer, observation: Observation, truth: Truth) -> list[GraspCandidate]:
    """Ask a proposer: a privileged one gets the truth, any other only the observation, with the scene
    sealed meanwhile (reaching for it raises TruthAccessError naming the proposer)."""
    if is_privileged(proposer):
        return proposer.propose(observation, truth)
    with sealed(truth.scene, getattr(proposer, "name", type(proposer).__name__)):
        return proposer.propose(observation)


@dataclass(frozen=True)
class _Registered:
    """A registered proposer: its class ("module:Class", imported when first needed), the options its name
    fixes and the defaults it brings (a user's options may change those)."""

    target: str
    fixed: dict = field(default_factory=dict)
    defaults: dict = field(default_factory=dict)

    def cls(self) -> type:
        module, _, name = self.target.partition(":")
        return getattr(importlib.import_module(module), name)

    def options(self, kwargs: dict) -> dict:
        taken = sorted(set(kwargs) & set(self.fixed))
        if taken:
            raise ConfigError(f"proposer option {taken[0]} is fixed by the proposer's name")
        return {**self.fixed, **self.defaults, **kwargs}

    def __call__(self, **kwargs) -> Proposer:
        return self.cls()(**self.options(kwargs))


def _yolo(model: str, name: str | None = None, **defaults) -> _Registered:
    """A YOLO-family proposer of one model; `name`: the proposer's name where it differs."""
    return _Registered("detector.yolo.proposer:YOLOProposer", {"model": model, "name": name}, defaults)


PROPOSERS: dict[str, Callable[..., Proposer]] = {
    "oracle": _Registered("detector.oracle:OracleProposer"),
    "classical": _Registered("detector.classical_proposer:ClassicalProposer"),
    **{name: _yolo(name) for name in ("yolov8-n", "yolov8-p2-n", "soe-yolov8-n")},
    "csam-yolo": _yolo("csam-yolov8-n", "csam-yolo"),  # S3
    "yolox-shrink": _yolo("yolox-shrink-n", "yolox-shrink", grasp="aspect"),  # S1
    "yolox": _yolo("yolox-n", "yolox", grasp="aspect"),  # S1's baseline: YOLOX's decode
    "bag-suction": _yolo("yolov8-n", "bag-suction", grasp="suction"),  # S2
    "msgd": _Registered("detector.msgd.proposer:MSGDProposer"),  # S4
}


def check_proposer(name: str, kwargs: dict) -> None:
    """That `name` is registered and takes these options, without building it (no weights are loaded); the
    error names the valid names or options.  The values are checked when the proposer is built."""
    if "privileged" in kwargs:
        raise ConfigError("privileged is not a proposer option: only the oracle receives ground truth, and it "
                          "declares so itself")
    try:
        factory = PROPOSERS[name]
    except KeyError:
        raise ConfigError(f"unknown proposer {name!r}; valid: {', '.join(PROPOSERS)}") from None
    target, options = (factory.cls(), factory.options(kwargs)) if isinstance(factory, _Registered) else \
        (factory, kwargs)
    signature = inspect.signature(target)
    try:
        signature.bind(**options)
    except TypeError:
        valid = [p for p in signature.parameters if p not in getattr(factory, "fixed", {}) and p != "self"]
        unknown = sorted(set(kwargs) - set(signature.parameters))
        raise ConfigError(f"proposer {name} has no option {unknown[0] if unknown else sorted(kwargs)!r}; valid: "
                          f"{', '.join(valid) or 'none'}") from None


def describe(proposer: Proposer) -> dict:
    """How a report names a proposer: its label (a learned model's variant and the modules it
    lacks), the network's backend and, for trained models, the training recipe of its weights."""
    return {"proposer_label": getattr(proposer, "label", proposer.name),
            "proposer_backend": getattr(proposer, "backend", "-"), "proposer_recipe": getattr(proposer, "recipe", "-")}


def make_proposer(name: str, **kwargs) -> Proposer:
    """Build a registered proposer; the error names the valid names or options."""
    check_proposer(name, kwargs)
    return PROPOSERS[name](**kwargs)
