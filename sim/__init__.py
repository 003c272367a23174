"""Scenes, part catalog, cameras and rendering.  Importing it registers one gymnasium id per scene."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering, as the CLI sets it; read when mujoco is imported

import gymnasium  # noqa: E402

GYM_IDS = {"binpick/Bin-v0": "bin-v0", "binpick/BinDense-v0": "bin-dense-v0", "binpick/Conveyor-v0": "conveyor-v0",
           "binpick/Bits-v0": "bits-v0", "binpick/Fixture-v0": "fixture-v0", "binpick/Household-v0": "household-v0",
           "binpick/Bags-v0": "bags-v0", "binpick/Heap-v0": "heap-v0", "binpick/HeapMixed-v0": "heap-mixed-v0"}
"""Gymnasium id -> scene id."""

for _gym_id, _scene in GYM_IDS.items():
    if _gym_id not in gymnasium.registry:
        gymnasium.register(id=_gym_id, entry_point="binpick.experiments.gym_env:BinPickEnv", kwargs={"scene": _scene})
