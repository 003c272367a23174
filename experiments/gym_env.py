"""Gymnasium environments `binpick/Bin-v0`, `binpick/Conveyor-v0`, ... (one per scene id, see
GYM_IDS): one step = one grasp attempt, through the same attempt path and judge as `binpick trials`.

Observation (what a real cell's sensors give): Dict(rgb (H, W, 3) uint8, depth (H, W) float32 m after
the scene's sensor model (0 = no reading), K (3, 3) float32 intrinsics px, T_world_camera (4, 4) float32
camera pose, OpenCV convention, m).  With `privileged=True` it also holds `segmentation` (H, W) int32
instance ids (-1 = no part): ground truth, for oracle-like agents and debugging only; results of such
an agent are not comparable with a sensor-only one.

Action: Box(5): (u, v) grasp centre px in the scene camera's image, angle rad (jaw axis from +u towards
+v), width_px (the part's width across the jaw, px), class_id (the class the agent says the part is,
rounded; sorting cells put the part where that class goes, never by its true class; -1 = none).

Reward: 1.0 when the attempt's outcome is SUCCESS (the intended part lifted >= 5 cm, held 1 s, put where
the workcell wants the named class; on a running belt the grasp is intercepted), 0.0 otherwise (a skip
call, SKIPPED, earns nothing: the episode is about picking).  The episode terminates when the pick area
is empty and is truncated after `max_attempts`.  `info` holds the outcome, its reason and the row.

Reset: a scene that blows up while settling is never handed out: a RuntimeWarning names its seed and another
scene is drawn (info["redraws"] counts them; SimulationInvalid after SETTLE_REDRAWS more).
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from binpick.controllers.attempt import act, perceive
from binpick.controllers.executor import GraspExecutor
from binpick.controllers.ik import ArmIK
from binpick.controllers.judge import Outcome, TrialRow
from binpick.controllers.start_pose import make_scene
from binpick.detector.candidates import GraspCandidate
from binpick.sim.catalog import CLASS_NAMES
from binpick.sim.config import SceneConfig, scene_config
from binpick.sim.errors import ConfigError
from binpick.sim.observation import capture


class _ActionProposer:
    """The agent's action as the one candidate of a proposer."""

    name = "agent"

    def __init__(self, candidate: GraspCandidate) -> None:
        self.candidate = candidate

    def propose(self, observation) -> list[GraspCandidate]:
        return [self.candidate]


class BinPickEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scene: str = "bin-v0", config: SceneConfig | None = None, max_attempts: int | None = None,
                 render_mode: str | None = None, privileged: bool = False, **overrides) -> None:
        base = config or scene_config(scene)
        self.config = base.replace(**overrides) if overrides else base
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode, self.privileged, self.scene_id = render_mode, bool(privileged), scene
        self.max_attempts = max_attempts or self.config.parts
        H, W = self.config.height, self.config.width
        space = {
            "rgb": spaces.Box(0, 255, (H, W, 3), np.uint8),
            "depth": spaces.Box(0.0, 100.0, (H, W), np.float32),
            "K": spaces.Box(-1e4, 1e4, (3, 3), np.float32),
            "T_world_camera": spaces.Box(-10.0, 10.0, (4, 4), np.float32),
        }
        if self.privileged:
            space["segmentation"] = spaces.Box(-1, self.config.parts - 1, (H, W), np.int32)
        self.observation_space = spaces.Dict(space)
        self.action_space = spaces.Box(
            low=np.array([0.0, 0.0, -np.pi, 1.0, -1.0], np.float32),
            high=np.array([W - 1, H - 1, np.pi, W, len(CLASS_NAMES) - 1], np.float32),
        )
        self.scene = make_scene(self.config)
        self.ik = ArmIK(robot=self.config.robot)
        self._captured = None
        self._attempts = 0

    def _observe(self) -> dict:
        obs, truth, _ = capture(self.scene)
        self._captured = (obs, truth)
        out = {"rgb": obs.rgb, "depth": obs.depth, "K": obs.K.astype(np.float32),
               "T_world_camera": obs.T_world_camera.astype(np.float32)}
        if self.privileged:
            out["segmentation"] = truth.seg
        return out

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)

        def warn(scene_seed, error):
            warnings.warn(f"scene seed {scene_seed}: {error}; drawing another scene", RuntimeWarning, stacklevel=3)

        scene_seed, redraws = self.scene.reset_drawing_again(lambda _: int(self.np_random.integers(0, 2**31 - 1)),
                                                             warn)
        self.executor = GraspExecutor(self.scene, self.ik)
        self._attempts = 0
        return self._observe(), {"scene_seed": scene_seed, "redraws": redraws, "parts_in_tray": self._parts_in_tray()}

    def _parts_in_tray(self) -> int:
        return sum(self.scene.in_pick_area(p) for p in self.scene.parts)

    def step(self, action):
        if self._captured is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (5,) or not np.all(np.isfinite(a)):
            raise ConfigError(f"action must be 5 finite numbers (u, v, angle, width_px, class_id), got {action!r}")
        a = np.clip(a, self.action_space.low, self.action_space.high)
        candidate = GraspCandidate(u=a[0], v=a[1], angle=a[2], width_px=a[3], score=1.0, class_id=int(round(a[4])))
        perception = perceive(self.scene, _ActionProposer(candidate), captured=self._captured)
        row = act(self.scene, self.executor, perception,
                  TrialRow(scene=self.scene_id, proposer="agent", sensor=self.config.sensor.label))
        if row.outcome != Outcome.SUCCESS.value:
            self.executor.go_home()
        self._attempts += 1
        obs = self._observe()
        left = self._parts_in_tray()
        reward = 1.0 if row.outcome == Outcome.SUCCESS.value else 0.0
        record = {k: v for k, v in row.to_dict().items() if k not in ("detect_s", "wall_s")}  # no timings: seeded
        info = {"outcome": row.outcome, "reason": row.reason, "target_instance": row.target_instance,
                "parts_in_tray": left, "row": record}
        return obs, reward, left == 0, self._attempts >= self.max_attempts and left > 0, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.scene.renderer.rgb("view")
        return None

    def close(self) -> None:
        self.scene.close()
