"""The one interface every grasp proposer implements, and the registry of proposers."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from detector.candidates import GraspCandidate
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


def _oracle(**kwargs) -> Proposer:
    from detector.oracle import OracleProposer

    return OracleProposer(**kwargs)


def _classical(**kwargs) -> Proposer:
    from detector.classical_proposer import ClassicalProposer

    return ClassicalProposer(**kwargs)


def _msgd(**kwargs) -> Proposer:
    from detector.msgd.proposer import MSGDProposer

    return MSGDProposer(**kwargs)


def _yolo(model: str, name: str | None = None, **defaults) -> Callable[..., Proposer]:
    """A YOLO-family proposer of one model; `name`: the proposer's name where it differs;
    `defaults`: its options unless given."""
    def make(**kwargs) -> Proposer:
        from detector.yolo.proposer import YOLOProposer

        return YOLOProposer(model=model, name=name, **{**defaults, **kwargs})

    return make


PROPOSERS: dict[str, Callable[..., Proposer]] = {
    "oracle": _oracle,
    "classical": _classical,
    **{name: _yolo(name) for name in ("yolov8-n", "yolov8-p2-n", "soe-yolov8-n")},
    "csam-yolo": _yolo("csam-yolov8-n", "csam-yolo"),  # S3
    "yolox-shrink": _yolo("yolox-shrink-n", "yolox-shrink", grasp="aspect"),  # S1
    "yolox": _yolo("yolox-n", "yolox", grasp="aspect"),  # S1's baseline: YOLOX's decode
    "bag-suction": _yolo("yolov8-n", "bag-suction", grasp="suction"),  # S2
    "msgd": _msgd,  # S4
}


def describe(proposer: Proposer) -> dict:
    """How a report names a proposer: its label (a learned model's variant and the modules it
    lacks), the network's backend and, for trained models, the training recipe of its weights."""
    return {"proposer_label": getattr(proposer, "label", proposer.name),
            "proposer_backend": getattr(proposer, "backend", "-"), "proposer_recipe": getattr(proposer, "recipe", "-")}


def make_proposer(name: str, **kwargs) -> Proposer:
    """Build a registered proposer; the error names the valid ones."""
    if "privileged" in kwargs:
        raise ValueError("privileged is not a proposer option: only the oracle receives ground truth, and it "
                         "declares so itself")
    try:
        factory = PROPOSERS[name]
    except KeyError:
        raise ValueError(f"unknown proposer {name!r}; valid: {', '.join(PROPOSERS)}") from None
    return factory(**kwargs)
