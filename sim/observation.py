"""What a proposer may see (Observation) and what only the judge and the oracle may (Truth).

An Observation holds what a real cell's sensors give: the camera's RGB and its depth after the
sensor model, the intrinsics and camera pose the cell believes (the calibration estimate where
calibration is in the loop), the frame's time, the camera's name and, on a belt, the belt
encoder's velocity.  Ground truth (instance segmentation, part labels, the Scene itself) is a
separate Truth, handed only to a proposer that declares itself privileged (the oracle).

`sealed(scene, who)` makes the Scene unreachable while a non-privileged proposer runs: any
attribute read of it raises TruthAccessError naming the proposer and what it touched.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np

from binpick.sim.camera import Frame
from binpick.sim.errors import TruthAccessError


@dataclass(frozen=True, kw_only=True)
class Observation:
    """One camera's observation, as a real cell would have it.

    rgb: (H, W, 3) uint8.  depth: (H, W) float32 planar depth, m, after the sensor model (0 = no
    reading).  K: (3, 3) intrinsics, px.  T_world_camera: (4, 4) camera pose, OpenCV convention
    (x right, y down, z forward), m: the cell's belief, i.e. the calibration estimate under
    `camera_pose=estimated`.  time: simulated seconds at the exposure.  camera: the camera's name.
    belt_velocity: (3,) world m/s of the surface the parts ride on as the belt encoder reports it,
    None where there is no running belt.  max_tilt_deg: how far from straight down the cell lets a finger
    approach tilt (GraspCandidate.approach), degrees; 0: top-down only (the cell's own setting, as its
    controller knows its bin).  heap: the parts lie heaped on one another (a poured deep bin, as its controller
    knows), so the finger columns beside a part hold its neighbours at every height.
    """

    rgb: np.ndarray
    depth: np.ndarray
    K: np.ndarray
    T_world_camera: np.ndarray
    time: float
    camera: str
    belt_velocity: np.ndarray | None = None
    max_tilt_deg: float = 0.0
    heap: bool = False

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the images, px."""
        return self.depth.shape


@dataclass(frozen=True, kw_only=True)
class Truth:
    """Ground truth of one observation: for the judge and privileged proposers only.

    seg: (H, W) int32 part instance index, -1 where no part is seen.  labels: PartLabel of every
    part (unseen parts have box None), or of the labeled parts of a dataset frame.  K,
    T_world_camera: the true intrinsics and camera pose.  scene: the live Scene (None for a frame
    read from a dataset).
    """

    seg: np.ndarray
    labels: tuple
    K: np.ndarray
    T_world_camera: np.ndarray
    scene: object | None = None


def observation_of(frame: Frame, camera: str, belt_velocity=None, K: np.ndarray | None = None,
                   T_world_camera: np.ndarray | None = None, max_tilt_deg: float = 0.0,
                   heap: bool = False) -> Observation:
    """The Observation of a rendered or recorded Frame; K and T_world_camera: what the cell believes
    (default: the frame's own, i.e. the true camera)."""
    v = None if belt_velocity is None else np.asarray(belt_velocity, dtype=float)
    if v is not None and not np.linalg.norm(v) > 0:
        v = None
    return Observation(rgb=frame.rgb, depth=frame.depth, K=frame.K if K is None else K,
                       T_world_camera=frame.T_world_camera if T_world_camera is None else T_world_camera,
                       time=frame.time, camera=camera, belt_velocity=v, max_tilt_deg=max_tilt_deg,
                       heap=heap)


def capture(scene, camera: str | None = None, calibration=None,
            labels: bool = True) -> tuple[Observation, Truth, Frame]:
    """Render the scene's camera once: (Observation, Truth, the rendered Frame).

    calibration: an estimate with K and T_world_camera (controllers.calibration), which the
    observation then carries; the truth keeps the true camera.  labels: False leaves Truth.labels empty
    (they cost renders of every part alone), for a caller that needs the truth's camera and scene only."""
    from binpick.sim.labels import ground_truth

    camera = camera or scene.camera
    frame = scene.observe(camera)
    K, T = (None, None) if calibration is None else (calibration.K, calibration.T_world_camera)
    obs = observation_of(frame, camera, scene.cell.surface_velocity(), K, T, scene.config.max_tilt_deg,
                         scene.cell.pours)
    truth = Truth(seg=frame.seg, labels=tuple(ground_truth(scene, frame, camera)) if labels else (), K=frame.K,
                  T_world_camera=frame.T_world_camera, scene=scene)
    return obs, truth, frame


class _SealedScene:
    """Stands in for a Scene's class while it is sealed: every attribute read raises."""

    def __getattribute__(self, name: str):
        who = object.__getattribute__(self, "_sealed_for")
        raise TruthAccessError(f"proposer {who!r} touched the scene's {name!r}: ground truth is for the judge "
                               "and the privileged oracle; a proposer sees only its Observation")

    def __setattr__(self, name: str, value) -> None:
        self.__getattribute__(name)


_SEALED_CLASSES: dict[type, type] = {}


@contextlib.contextmanager
def sealed(scene, who: str):
    """While inside, any attribute access of `scene` raises TruthAccessError naming `who`."""
    if scene is None:
        yield
        return
    cls = type(scene)
    if cls not in _SEALED_CLASSES:
        _SEALED_CLASSES[cls] = type(f"Sealed{cls.__name__}", (_SealedScene, cls), {})
    object.__setattr__(scene, "_sealed_for", who)
    object.__setattr__(scene, "__class__", _SEALED_CLASSES[cls])
    try:
        yield
    finally:
        object.__setattr__(scene, "__class__", cls)
        del scene._sealed_for
