"""The one interface every grasp proposer implements, and the registry of proposers."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from detector.candidates import GraspCandidate
from sim.camera import Frame


class Proposer(Protocol):
    """propose(frame) -> candidates sorted by score, best first.

    reset(scene) is called once after every scene reset, before the first propose();
    proposers that learn nothing from the scene ignore it.
    """

    name: str

    def reset(self, scene) -> None: ...

    def propose(self, frame: Frame) -> list[GraspCandidate]: ...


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
    try:
        factory = PROPOSERS[name]
    except KeyError:
        raise ValueError(f"unknown proposer {name!r}; valid: {', '.join(PROPOSERS)}") from None
    return factory(**kwargs)
