"""Where a process's time goes: cumulative seconds spent in physics steps, render passes and IK solves
(`binpick bench` reads them around each trial to put a trial's wall time beside its parts).

Counters are per process and only ever grow; read `snapshot()` before and after and subtract.  Timing costs
two perf_counter calls per counted call (well under a microsecond)."""

from __future__ import annotations

import time

_TOTALS = {"physics_s": 0.0, "physics_steps": 0, "render_s": 0.0, "renders": 0, "ik_s": 0.0, "ik_solves": 0}


class timed:
    """with timed(kind, count): add the time inside to KIND_s and `count` to the matching counter (kind: physics,
    render, ik).  A class, not a generator: it runs on every control step."""

    __slots__ = ("kind", "count", "t")

    def __init__(self, kind: str, count: int = 1) -> None:
        self.kind, self.count = kind, count

    def __enter__(self) -> None:
        self.t = time.perf_counter()

    def __exit__(self, *exc) -> None:
        _TOTALS[f"{self.kind}_s"] += time.perf_counter() - self.t
        _TOTALS[_COUNTERS[self.kind]] += self.count


_COUNTERS = {"physics": "physics_steps", "render": "renders", "ik": "ik_solves"}


def snapshot() -> dict:
    """The counters now (a copy)."""
    return dict(_TOTALS)


def since(before: dict) -> dict:
    """What the counters grew by since `before` (a snapshot)."""
    return {k: v - before[k] for k, v in _TOTALS.items()}
