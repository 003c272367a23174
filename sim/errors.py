"""binpick's errors, one tree: everything binpick raises on purpose is a BinpickError."""

from __future__ import annotations


class BinpickError(Exception):
    """Root of binpick's own errors."""


class SimulationInvalid(BinpickError):
    """The physics blew up (a non-finite state or a MuJoCo warning); the trial is SIM_INVALID."""


class TruthAccessError(BinpickError):
    """A proposer that does not declare itself privileged reached for ground truth."""


class NoDepthError(BinpickError, ValueError):
    """The depth image gives nothing to grasp at a candidate (no valid reading at its centre)."""
