"""Gymnasium environments `binpick/Bin-v0`, `binpick/Conveyor-v0`, ... (one per scene id, see
GYM_IDS): one step = one grasp attempt.

Observation: Dict(rgb (H, W, 3) uint8, depth (H, W) float32 metres, segmentation
(H, W) int32 instance ids, -1 = no part).  Action: (u, v, angle, width_px) in the scene
camera's image.  Reward 1.0 when the attempt succeeds (part lifted >= 5 cm, held 1 s,
put where the workcell wants it; on a running belt the grasp is intercepted).  The
episode terminates when the pick area is empty and is truncated
after `max_attempts`.  `info` holds the outcome and its reason.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from controllers.executor import GraspExecutor
from controllers.ik import ArmIK
from controllers.outcome import Outcome
from detector.candidates import GraspCandidate
from detector.lifting import lift
from sim.config import SceneConfig, scene_config
from sim.scene import Scene


class BinPickEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scene: str = "bin-v0", config: SceneConfig | None = None, max_attempts: int | None = None,
                 render_mode: str | None = None, **overrides) -> None:
        base = config or scene_config(scene)
        self.config = base.replace(**overrides) if overrides else base
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.max_attempts = max_attempts or self.config.parts
        H, W = self.config.height, self.config.width
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (H, W, 3), np.uint8),
            "depth": spaces.Box(0.0, 100.0, (H, W), np.float32),
            "segmentation": spaces.Box(-1, self.config.parts - 1, (H, W), np.int32),
        })
        self.action_space = spaces.Box(
            low=np.array([0.0, 0.0, -np.pi, 1.0], np.float32),
            high=np.array([W - 1, H - 1, np.pi, W], np.float32),
        )
        self.scene = Scene(self.config)
        self.ik = ArmIK(robot=self.config.robot)
        self._frame = None
        self._attempts = 0

    def _observe(self) -> dict:
        self._frame = self.scene.observe()
        return {"rgb": self._frame.rgb, "depth": self._frame.depth, "segmentation": self._frame.seg}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        scene_seed = int(self.np_random.integers(0, 2**31 - 1))
        self.scene.reset(scene_seed)
        self.executor = GraspExecutor(self.scene, self.ik)
        self._attempts = 0
        return self._observe(), {"scene_seed": scene_seed, "parts_in_tray": self._parts_in_tray()}

    def _parts_in_tray(self) -> int:
        return sum(self.scene.in_pick_area(p) for p in self.scene.parts)

    def step(self, action):
        if self._frame is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 4 finite numbers (u, v, angle, width_px), got {action!r}")
        a = np.clip(a, self.action_space.low, self.action_space.high)
        candidate = GraspCandidate(u=a[0], v=a[1], angle=a[2], width_px=a[3], score=1.0)
        seg = self._frame.seg[int(round(a[1])), int(round(a[0]))]
        target = int(seg) if seg >= 0 else None
        try:
            attempt = self.executor.execute(lift(candidate, self._frame, tool=self.scene.tool), target,
                                            surface_velocity=self.scene.cell.surface_velocity(),
                                            t_observed=self._frame.time)
            outcome, reason = attempt.outcome, attempt.reason
        except ValueError as e:
            outcome, reason = Outcome.MISSED, str(e)
        if outcome is not Outcome.SUCCESS:
            self.executor.go_home()
        self._attempts += 1
        obs = self._observe()
        left = self._parts_in_tray()
        reward = 1.0 if outcome is Outcome.SUCCESS else 0.0
        info = {"outcome": outcome.value, "reason": reason, "target_instance": target, "parts_in_tray": left}
        return obs, reward, left == 0, self._attempts >= self.max_attempts and left > 0, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.scene.renderer.rgb("view")
        return None

    def close(self) -> None:
        self.scene.close()
