"""Stepping MuJoCo and telling a blown-up simulation: every step of binpick goes through step_physics, and
every check of a state through check_simulation; both raise SimulationInvalid."""

from __future__ import annotations

import mujoco
import numpy as np

from binpick.sim.errors import SimulationInvalid
from binpick.sim.timing import timed


def step_physics(m: mujoco.MjModel, d: mujoco.MjData, steps: int, when: str) -> None:
    """`steps` MuJoCo steps.  A fatal MuJoCo error (an exploding contact set overflowing the arena,
    mj_stackAlloc) is SimulationInvalid, as a blow-up is: the state is beyond what the model can hold."""
    try:
        with timed("physics", steps):
            for _ in range(steps):
                mujoco.mj_step(m, d)
    except mujoco.FatalError as e:
        raise SimulationInvalid(f"simulation failed while {when}: {str(e).splitlines()[0]}") from None


def contacts_at(m: mujoco.MjModel, qpos: np.ndarray, scratch: mujoco.MjData | None = None) -> mujoco.MjData:
    """The contacts the model has at joint positions qpos (kinematics and collision detection only), in a scratch
    MjData (`scratch`, or a new one): the simulation's own data is not touched, and sleeping bodies, which have no
    contacts of their own, are awake there."""
    scratch = mujoco.MjData(m) if scratch is None else scratch
    scratch.qpos[:] = qpos
    mujoco.mj_kinematics(m, scratch)
    mujoco.mj_collision(m, scratch)
    return scratch


def check_simulation(m: mujoco.MjModel, d: mujoco.MjData, when: str) -> None:
    """Raise SimulationInvalid where the state is non-finite or MuJoCo warned (it then resets the state
    itself, which would otherwise pass for parts at rest)."""
    warnings = d.warning.number
    if np.count_nonzero(warnings) or not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
        bad = [mujoco.mjtWarning(int(i)).name for i in np.flatnonzero(warnings)]
        raise SimulationInvalid(f"simulation unstable while {when}: {', '.join(bad) or 'non-finite state'}")
