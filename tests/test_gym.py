import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import binpick  # noqa: F401  (registers binpick/Bin-v0)

SMALL = {"parts": 3, "width": 160, "height": 120}


def test_check_env_passes():
    env = gym.make("binpick/Bin-v0", max_attempts=2, **SMALL)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def _rollout(seed: int):
    env = gym.make("binpick/Bin-v0", max_attempts=2, privileged=True, **SMALL)
    obs, info = env.reset(seed=seed)
    frames, rewards, infos = [obs], [], []
    labels = env.unwrapped.scene
    # Aim at the first visible part's pixel centroid, jaw across the image x axis.
    for _ in range(2):
        seg = obs["segmentation"]
        ids = [i for i in range(len(labels.parts)) if (seg == i).any()]
        vv, uu = np.nonzero(seg == ids[0]) if ids else (np.array([60]), np.array([80]))
        action = np.array([uu.mean(), vv.mean(), 0.0, 12.0, -1], np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        frames.append(obs)
        rewards.append(reward)
        infos.append(info["outcome"])
        if terminated or truncated:
            break
    env.close()
    return frames, rewards, infos


def test_same_seed_same_rollout():
    a, b = _rollout(11), _rollout(11)
    assert a[1] == b[1] and a[2] == b[2]
    for fa, fb in zip(a[0], b[0], strict=True):
        for key in ("rgb", "depth", "segmentation"):
            np.testing.assert_array_equal(fa[key], fb[key])


def test_reset_draws_again_where_settling_blows_up():
    import pytest

    from binpick.experiments.gym_env import BinPickEnv
    from binpick.sim.config import FaultConfig, SceneConfig
    from binpick.sim.errors import SimulationInvalid

    faulty = SceneConfig(fault=FaultConfig(settle_blowup=0.5), **SMALL)
    env = BinPickEnv("bin-v0", config=faulty)
    seed = next(s for s in range(50) if faulty.fault.settle_blows_up(
        int(np.random.default_rng(s).integers(0, 2**31 - 1))))  # gymnasium's np_random of reset(seed=s)
    with pytest.warns(RuntimeWarning, match="blew up|non-finite|unstable") as caught:
        obs, info = env.reset(seed=seed)
    assert info["redraws"] == len(caught) >= 1 and not faulty.fault.settle_blows_up(info["scene_seed"])
    assert np.isfinite(env.unwrapped.scene.data.qpos).all() and obs["depth"].max() > 0
    env.close()
    always = BinPickEnv("bin-v0", config=SceneConfig(fault=FaultConfig(settle_blowup=1.0), **SMALL))
    with pytest.warns(RuntimeWarning), pytest.raises(SimulationInvalid, match="in 4 scene draws"):
        always.reset(seed=0)
    always.close()
