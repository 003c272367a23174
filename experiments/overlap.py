"""Held-out or not: do a run's test scenes overlap the scenes a learned proposer was trained on?

A weights file records its training scenes (detector.dataset.training_record: scene key -> seeds);
a trial run's scenes are its trial seeds in its scene config, an eval's those its frames record.
"""

from __future__ import annotations

import sys


def training_scenes(proposer) -> dict[str, set[int]]:
    """Scene key -> seeds the proposer's weights were trained on (empty for proposers without weights, and
    for weights made before training recorded its scenes)."""
    extra = getattr(getattr(proposer, "net", None), "weights_extra", None) or {}
    out: dict[str, set[int]] = {}
    for d in extra.get("training_data", ()):
        for key, seeds in d["scenes"].items():
            out.setdefault(key, set()).update(seeds)
    return out


def overlap_warning(name: str, proposer, scenes: dict[str, list[int]]) -> str | None:
    """One warning line where some of `scenes` (key -> seeds) are training scenes of the proposer, else None."""
    train = training_scenes(proposer)
    total = sum(len(set(seeds)) for seeds in scenes.values())
    shared = sum(len(train.get(key, set()) & set(seeds)) for key, seeds in scenes.items())
    if not shared:
        return None
    return (f"warning: {shared} of {total} test scenes are scenes {name}'s weights were trained on: "
            "its figures here are not held out")


def warn_overlap(name: str, proposer, scenes: dict[str, list[int]]) -> str | None:
    """overlap_warning, printed to stderr where there is one; returns it."""
    line = overlap_warning(name, proposer, scenes)
    if line:
        print(line, file=sys.stderr)
    return line
