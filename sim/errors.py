"""binpick's errors, one tree: everything binpick raises on purpose is a BinpickError.

    BinpickError
    ├── ConfigError        bad input: an option, a name or a value (exit 2)
    ├── FileFormatError    a file binpick reads is damaged or of another kind (exit 2)
    │   ├── DatasetError   ... a dataset folder
    │   └── WeightsError   ... a weights file or checkpoint
    ├── RunFolderError     a run folder in use, made by another run, or not one (exit 2)
    ├── NoGraspError       the sensor data gives nothing to grasp here (the harness records it)
    │   └── NoDepthError   ... no valid depth
    ├── SimulationInvalid  the physics blew up (the trial is SIM_INVALID; exit 1 where it escapes)
    ├── TruthAccessError   a proposer reached for ground truth (exit 1)
    └── WorkerDied         a worker process died (exit 1; --resume carries on)

The input errors also derive from ValueError, so Python callers may catch either.  The command line turns
the tree into one line on stderr; anything else is a bug and shows its traceback (exit 1).
"""

from __future__ import annotations


class BinpickError(Exception):
    """Root of binpick's own errors."""


class ConfigError(BinpickError, ValueError):
    """Bad input: an unknown name, a value out of range, options that do not go together."""


class FileFormatError(BinpickError, ValueError):
    """A file binpick reads is damaged, incomplete or of another kind; the message names it."""


class DatasetError(FileFormatError):
    """A dataset folder that is missing, corrupt, unfinished or inconsistent."""


class WeightsError(FileFormatError):
    """A weights file or training checkpoint that is missing, damaged or of another kind."""


class RunFolderError(BinpickError, ValueError):
    """A run folder that another run holds, that holds another run, or that is not a run folder."""


class NoGraspError(BinpickError, ValueError):
    """The sensor data gives nothing to grasp at a candidate (an empty box, no edges, too few points)."""


class NoDepthError(NoGraspError):
    """The depth image gives nothing to grasp at a candidate (no valid reading at its centre)."""


class SimulationInvalid(BinpickError):
    """The physics blew up (a non-finite state, a MuJoCo warning or fatal error); the trial is SIM_INVALID."""


class TruthAccessError(BinpickError):
    """A proposer that does not declare itself privileged reached for ground truth."""


class WorkerDied(BinpickError):
    """A worker process ended without finishing its task (killed, out of memory, a crash in C code)."""
