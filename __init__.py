"""binpick: a closed-loop, simulated bin-picking benchmark on MuJoCo.

One import name; the rooms are its subpackages, each depending only on those before it:
`binpick.sim` (scenes, physics, rendering) < `binpick.detector` (proposers, datasets, training) <
`binpick.controllers` (IK, executor, judge) < `binpick.experiments` (trials, reports, CLI).
Importing binpick registers one gymnasium id per scene (`GYM_IDS`: gymnasium id -> scene id)."""

from binpick.sim import GYM_IDS

__all__ = ["GYM_IDS"]
