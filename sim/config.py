"""Scene configuration: frozen, validated at construction, variants by `dataclasses.replace`.

A scene id names a default config (SCENES); `--set name=value` changes fields of it
(`sensor.depth_noise=0.002` for the nested ones).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from binpick.sim.catalog import BIT_NAMES, CATALOG, S0_TYPES
from binpick.sim.errors import ConfigError
from binpick.sim.poses import MAX_TILT_DEG
from binpick.sim.robot import ROBOTS
from binpick.sim.sensor_config import SENSOR_PRESETS, SensorConfig

WORKCELL_NAMES = ("tray", "conveyor", "bits", "fixture", "table", "drum", "heap")
CAMERA_MOUNTS = ("fixed", "wrist")
CAMERA_POSES = ("true", "estimated")
MAX_BELT_SPEED = 0.2  # m/s: faster parts leave the reach before the arm can meet them
MAX_PARTS = 40  # parts laid out in a tray, on a belt or a table
MAX_HEAP_PARTS = 200  # parts poured into the heap cell's carrier
OMITTED_AT_DEFAULT = ("occlusion", "one_type", "max_tilt_deg")  # left out of a recorded config where 0 / false
MAX_OCCLUSION = 0.9  # share of a part's visible area: above it too little of the part is left to see


@dataclass(frozen=True, kw_only=True)
class RandomizationConfig:
    """Per-trial randomization, every draw from the trial seed (all off by default).

    light_levels: light levels (as `light`) drawn from uniformly (S0's robustness test: 1.0, 0.8,
    0.6, 0.4); empty = the config's `light`.  light_dir_deg: largest tilt of the key light.
    colours: draw part colours within their material's jitter.  surfaces: draw the colour of the
    table and of every floor the parts lie on, and give them a speckled texture.  camera_mm, camera_deg: largest
    position and angle jitter of the fixed camera (its true pose is what the frame reports).
    """

    light_levels: tuple[float, ...] = ()
    light_dir_deg: float = 0.0
    colours: bool = False
    surfaces: bool = False
    camera_mm: float = 0.0
    camera_deg: float = 0.0

    def __post_init__(self) -> None:
        if any(not 0.0 <= x <= 4.0 for x in self.light_levels):
            raise ConfigError(f"randomize.light_levels must lie in [0, 4], got {self.light_levels}")
        if not 0.0 <= self.light_dir_deg <= 60.0:
            raise ConfigError(f"randomize.light_dir_deg must be 0-60, got {self.light_dir_deg}")
        if not 0.0 <= self.camera_mm <= 50.0 or not 0.0 <= self.camera_deg <= 10.0:
            raise ConfigError("randomize.camera_mm must be 0-50 and randomize.camera_deg 0-10")


@dataclass(frozen=True, kw_only=True)
class FaultConfig:
    """Faults for tests, off by default (`--set fault.NAME=VALUE`): they reach the recovery paths.

    settle_blowup: probability, drawn from the scene seed, that settling blows up (a part is given a
    non-finite velocity before the first step): the trial is SIM_INVALID, datagen draws the scene again.
    worker_exit: the trial index (or datagen sequence) at which a worker process dies abruptly (-1: none);
    only in worker processes (--workers >= 2).
    enospc: the K-th file write of the command's own process (a result row, a frame's record, an export)
    fails half-way with "No space left on device" (0: none); with --workers >= 2 only the parent's writes
    (rows, exports) count.
    worker_exit and enospc are events of one process, not conditions of the run: they are left out of the
    run's recorded config (EVENTS), so the run resumes without them.
    """

    EVENTS = ("worker_exit", "enospc")

    settle_blowup: float = 0.0
    worker_exit: int = -1
    enospc: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.settle_blowup <= 1.0:
            raise ConfigError(f"fault.settle_blowup must be a probability in [0, 1], got {self.settle_blowup}")
        if self.worker_exit < -1:
            raise ConfigError(f"fault.worker_exit must be a trial index or -1 (none), got {self.worker_exit}")
        if self.enospc < 0:
            raise ConfigError(f"fault.enospc must be a write count, 1 or more (0: none), got {self.enospc}")

    def settle_blows_up(self, scene_seed: int) -> bool:
        """Whether the scene of this seed is given a settle blow-up (a draw of its own from the seed)."""
        return bool(self.settle_blowup) and np.random.default_rng([scene_seed, 17]).uniform() < self.settle_blowup


@dataclass(frozen=True, kw_only=True)
class SceneConfig:
    """Everything that defines a scene; the seed picks the rest.

    workcell: one of WORKCELL_NAMES.  robot: one of sim.robot.ROBOTS (the same gripper on each). parts: number of
    parts dropped in (1-40; 1-200 poured into the heap cell).  part_types: catalog names drawn from, uniformly.
    one_type: every part of a scene is of one type, drawn from part_types by the seed (a bin of one part).
    part_files: parts files (sim/part_files.py) whose part types part_types may name, loaded (and registered in the
    catalog) with the config.  pile: drop the parts onto each other (a dense pile) instead of apart. clutter:
    occluders (paper labels, cable pieces) dropped on top.  occlusion: share of each rigid part's visible area
    (0-0.9) hidden by a paper strip drawn just above it after settling (sim/occlusion.py; S0's synthetic occlusion,
    render only: the strip has no contacts, so the physics of the pick is unchanged).  belt_speed: conveyor speed,
    m/s. camera_mount: "fixed" (eye-to-hand, above the parts) or "wrist" (eye-in-hand, the arm starts at an
    observation pose).  camera_pose: what the perception is told: the "true" camera pose and intrinsics, or those
    "estimated" by checkerboard and hand-eye calibration each trial (controllers/calibration.py).  light: level of
    all the scene's light (key, fill and ambient), 1.0 = nominal.  width, height: image size, px. fovy: vertical
    field of view, degrees.  camera_height: fixed camera above the parts' surface, m.  quality: shadows and 4x
    multisampling (slower).  timestep: physics step, s.  settle_s: longest settling time, s. tray_size: inner size
    of the tray (or table area) holding the parts, m.  sensor, randomize, fault: see their classes.
    """

    workcell: str = "tray"
    robot: str = "ur5e"
    parts: int = 12
    part_types: tuple[str, ...] = ("screw_M3x12", "screw_M4x16", "screw_M5x20", "screw_M6x20", "washer_M6",
                                   "washer_M8", "washer_M10", "pin_3x16", "pin_4x20", "pin_6x24")
    part_files: tuple[str, ...] = ()
    one_type: bool = False
    pile: bool = False
    clutter: int = 0
    occlusion: float = 0.0
    max_tilt_deg: float = 0.0
    belt_speed: float = 0.0
    camera_mount: str = "fixed"
    camera_pose: str = "true"
    light: float = 1.0
    width: int = 640
    height: int = 480
    fovy: float = 25.0
    camera_height: float = 0.68
    quality: bool = False
    timestep: float = 0.002
    settle_s: float = 2.0
    tray_size: tuple[float, float] = (0.30, 0.22)
    sensor: SensorConfig = field(default_factory=lambda: SENSOR_PRESETS["structured-light"])
    randomize: RandomizationConfig = field(default_factory=RandomizationConfig)
    fault: FaultConfig = field(default_factory=FaultConfig)

    def __post_init__(self) -> None:
        if self.workcell not in WORKCELL_NAMES:
            raise ConfigError(f"unknown workcell {self.workcell!r}; valid: {', '.join(WORKCELL_NAMES)}")
        if self.robot not in ROBOTS:
            raise ConfigError(f"unknown robot {self.robot!r}; valid: {', '.join(ROBOTS)}")
        if self.workcell == "drum" and self.robot != "ur5e":
            raise ConfigError(f"the drum cell's soft bags need robot=ur5e (the {self.robot}'s joint defaults would "
                              "damp the bags' flex nodes, which MuJoCo refuses)")
        self._load_part_files()
        most = MAX_HEAP_PARTS if self.workcell == "heap" else MAX_PARTS
        if not 1 <= self.parts <= most:
            raise ConfigError(f"parts must be between 1 and {most} in the {self.workcell} cell, got {self.parts}")
        if not self.part_types:
            raise ConfigError(f"part_types must name at least one of: {', '.join(CATALOG)}")
        unknown = [t for t in self.part_types if t not in CATALOG]
        if unknown:
            raise ConfigError(f"unknown part type {unknown[0]!r}; valid: {', '.join(CATALOG)}")
        if self.workcell == "heap":
            self._check_heap()
        tools = {CATALOG[t].tool for t in self.part_types}
        if len(tools) > 1:
            raise ConfigError(f"part_types mix tools ({', '.join(sorted(tools))}); one scene has one tool")
        if not 0 <= self.clutter <= 20:
            raise ConfigError(f"clutter must be 0-20 occluders, got {self.clutter}")
        if not 0.0 <= self.occlusion <= MAX_OCCLUSION:
            raise ConfigError(f"occlusion must be 0-{MAX_OCCLUSION} (the share of each part's visible area hidden), "
                              f"got {self.occlusion}")
        if not 0.0 <= self.max_tilt_deg <= MAX_TILT_DEG:
            raise ConfigError(f"max_tilt_deg must be 0-{MAX_TILT_DEG:g} degrees from straight down, got "
                              f"{self.max_tilt_deg}")
        if self.max_tilt_deg and self.tool != "fingers":
            raise ConfigError("max_tilt_deg tilts finger approaches; a suction scene tilts the needle along the "
                              "surface normal itself (max_tilt_deg=0)")
        if self.occlusion and self.workcell == "drum":
            raise ConfigError("occlusion hides part of rigid parts; the drum cell's wash bags are soft (occlusion=0)")
        if not 0.0 <= self.belt_speed <= MAX_BELT_SPEED:
            raise ConfigError(f"belt_speed must be 0-{MAX_BELT_SPEED} m/s (the arm cannot intercept faster parts), "
                              f"got {self.belt_speed}")
        if self.belt_speed and self.workcell not in ("conveyor", "bits"):
            raise ConfigError(f"belt_speed needs a conveyor workcell (conveyor or bits), not {self.workcell!r}")
        if self.camera_pose not in CAMERA_POSES:
            raise ConfigError(f"camera_pose must be one of {CAMERA_POSES}, got {self.camera_pose!r}")
        if self.camera_mount not in CAMERA_MOUNTS:
            raise ConfigError(f"camera_mount must be one of {CAMERA_MOUNTS}, got {self.camera_mount!r}")
        if not 0.0 <= self.light <= 4.0:
            raise ConfigError(f"light must be between 0 and 4 (1.0 = nominal), got {self.light}")
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ConfigError(f"width and height must be 16-4096 px, got {self.width}x{self.height}")
        if not 5.0 <= self.fovy <= 120.0:
            raise ConfigError(f"fovy must be 5-120 degrees, got {self.fovy}")
        if not 0.2 <= self.camera_height <= 2.0:
            raise ConfigError(f"camera_height must be 0.2-2.0 m, got {self.camera_height}")
        if not 0.0002 <= self.timestep <= 0.005:
            raise ConfigError(f"timestep must be 0.2-5 ms, got {self.timestep} s")
        if not 0.1 <= self.settle_s <= 10.0:
            raise ConfigError(f"settle_s must be 0.1-10 s, got {self.settle_s}")
        if len(self.tray_size) != 2 or not all(0.1 <= s <= 0.5 for s in self.tray_size):
            raise ConfigError(f"tray_size must be two sides of 0.1-0.5 m (x,y), got {self.tray_size}")

    def _check_heap(self) -> None:
        """Heap parts pour (rigid, small, for the fingers) and fit the pour column (sim/layout.py)."""
        from binpick.sim.cells.heap import HeapCell

        loose = [t for t in self.part_types if not CATALOG[t].heapable]
        if loose:
            heapable = [n for n, t in CATALOG.items() if t.heapable]
            raise ConfigError(f"part type {loose[0]!r} has no heap rest pose (the heap cell pours rigid parts of "
                              f"at most 55 mm for the fingers); valid: {', '.join(heapable)}")
        if self.pile or self.belt_speed or self.camera_mount != "fixed":
            raise ConfigError("the heap cell pours its parts (pile=false), has no belt and a fixed camera")
        capacity = HeapCell(self).pour_capacity(self.part_types)
        if self.parts > capacity:
            raise ConfigError(f"{self.parts} parts of these types do not fit the heap cell's pour column: it holds "
                              f"at most {capacity}; use parts <= {capacity} or smaller part types")

    def _load_part_files(self) -> None:
        from binpick.sim.part_files import load_part_file

        for path in self.part_files:
            load_part_file(Path(path))

    def __setstate__(self, state: dict) -> None:
        """Unpickled (in a worker process): the parts files are loaded there too."""
        self.__dict__.update(state)
        self._load_part_files()

    @property
    def tool(self) -> str:
        """The scene's one tool: its part types' (the config checks they agree)."""
        return CATALOG[self.part_types[0]].tool

    def replace(self, **changes) -> SceneConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The config as recorded with a run (the fault events left out: FaultConfig.EVENTS; parts files, where
        there are any, with the digest of their contents and meshes)."""
        d = without_fault_events(dataclasses.asdict(self))
        if self.part_files:
            from binpick.sim.part_files import digest

            d["part_files_sha256"] = [digest(Path(p)) for p in self.part_files]
        else:
            del d["part_files"]
        for name in OMITTED_AT_DEFAULT:  # configs recorded before these options existed keep their digest
            if not d[name]:
                del d[name]
        return d


def without_fault_events(config: dict) -> dict:
    """A recorded config (or any dict holding one) without FaultConfig.EVENTS, also where older binpick wrote
    them."""
    out = {}
    for k, v in config.items():
        if k == "fault" and isinstance(v, dict):
            v = {f: x for f, x in v.items() if f not in FaultConfig.EVENTS}
        elif isinstance(v, dict):
            v = without_fault_events(v)
        out[k] = v
    return out


HEAP_TYPES = ("screw_M3x12", "screw_M4x16", "screw_M5x20", "screw_M6x20", "pin_3x16", "pin_4x20", "pin_6x24",
              "washer_M6", "washer_M8", "washer_M10")
"""heap-v0's part types: the screws, pins and washers industrial bins hold by the hundred."""

SCENES: dict[str, SceneConfig] = {
    "bin-v0": SceneConfig(),
    "bin-dense-v0": SceneConfig(parts=16, part_types=S0_TYPES, pile=True, clutter=4, settle_s=3.0),
    "conveyor-v0": SceneConfig(workcell="conveyor", parts=3, belt_speed=0.1,
                               part_types=("screw_M4x16", "screw_M5x20", "washer_M8", "washer_M10", "pin_4x20",
                                           "pin_6x24", "ring_terminal_M4", "ring_terminal_M5")),
    "bits-v0": SceneConfig(workcell="bits", parts=1, part_types=BIT_NAMES),
    "fixture-v0": SceneConfig(workcell="fixture", parts=6,
                              part_types=("pin_4x20", "ring_terminal_M5", "fork_terminal_M5", "connector_4p")),
    "household-v0": SceneConfig(workcell="table", parts=6, camera_mount="wrist", fovy=58.0, tray_size=(0.50, 0.40),
                                part_types=("tissue_pack", "cup", "stick", "glue_tube", "cream_jar", "cola_can"),
                                sensor=SENSOR_PRESETS["active-stereo"]),
    "bags-v0": SceneConfig(workcell="drum", parts=9, pile=True, part_types=("wash_bag_S", "wash_bag_M"), fovy=40.0,
                           camera_height=0.75, settle_s=3.0),
    "heap-v0": SceneConfig(workcell="heap", parts=100, one_type=True, fovy=23.0, camera_height=0.9, settle_s=4.0,
                           max_tilt_deg=MAX_TILT_DEG, part_types=HEAP_TYPES),
    "heap-mixed-v0": SceneConfig(workcell="heap", parts=100, fovy=23.0, camera_height=0.9, settle_s=4.0,
                                 max_tilt_deg=MAX_TILT_DEG, part_types=HEAP_TYPES),
}
"""Registered scene ids and their default configs."""


def scene_key(scene_id: str, config: SceneConfig | dict) -> str:
    """What names a scene beside its seed: "bin-v0:" and a digest of the config (the same seed in the same
    config gives the same scene)."""
    import hashlib
    import json

    d = config.to_dict() if isinstance(config, SceneConfig) else config
    return f"{scene_id}:{hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]}"


def scene_config(scene_id: str) -> SceneConfig:
    """Default config of a registered scene; the error names the valid ids."""
    try:
        return SCENES[scene_id]
    except KeyError:
        raise ConfigError(f"unknown scene {scene_id!r}; valid: {', '.join(SCENES)}") from None
