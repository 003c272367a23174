"""`binpick datagen`: seeded synthetic RGB-D frames with instance masks and grasp labels.

Frames come in sequences of consecutive frames of one scene, 1/30 s apart (the scene's
own motion, none yet on static trays); splits are drawn per sequence, so neighbouring
frames never cross splits.  `split_mode="object"` (S4's object-wise split) gives each
split its own part types.  Every frame is written image-first, JSON-last, so a killed
run resumes at the first incomplete sequence.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binpick.controllers.start_pose import make_scene
from binpick.detector import dataset
from binpick.experiments.limits import MAX_FRAMES, MAX_SEQUENCE_LENGTH
from binpick.experiments.results import check_count, check_seed, claimed
from binpick.experiments.workers import LOCAL, Backend, parallel
from binpick.sim.config import SceneConfig, scene_key
from binpick.sim.errors import ConfigError, SimulationInvalid
from binpick.sim.files import append_row, run_lock, write_fault, write_json_atomic
from binpick.sim.labels import ground_truth
from binpick.sim.physics import step_physics

FRAME_DT = 1.0 / 30.0
SPLIT_MODES = ("sequence", "object")


@dataclass(frozen=True, kw_only=True)
class DatagenSpec:
    """scene: scene id.  frames: total frames.  sequence_length: consecutive frames per scene.
    split_ratios: train:val:test weights.  split_mode: "sequence" or "object".
    float_depth: also store float32 depth."""

    scene: str
    scene_config: SceneConfig
    frames: int
    seed: int = 0
    sequence_length: int = 1
    split_ratios: tuple[int, int, int] = (7, 1, 2)
    split_mode: str = "sequence"
    float_depth: bool = False

    def __post_init__(self) -> None:
        check_seed(self.seed)
        check_count(self.frames, "--frames", 1, MAX_FRAMES)
        check_count(self.sequence_length, "--sequence-length", 1, MAX_SEQUENCE_LENGTH)
        if len(self.split_ratios) != 3 or min(self.split_ratios) < 0 or sum(self.split_ratios) == 0:
            raise ConfigError(f"splits must be three non-negative weights like 7:1:2, got {self.split_ratios}")
        if self.split_mode not in SPLIT_MODES:
            raise ConfigError(f"split_mode {self.split_mode!r} is unknown; valid: {', '.join(SPLIT_MODES)}")
        if self.split_mode == "object" and len(self.scene_config.part_types) < 3:
            raise ConfigError("an object-wise split needs at least 3 part types")

    @property
    def sequences(self) -> int:
        return math.ceil(self.frames / self.sequence_length)

    def frames_in(self, sequence: int) -> int:
        return min(self.sequence_length, self.frames - sequence * self.sequence_length)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["scene_config"] = self.scene_config.to_dict()
        return json.loads(json.dumps(d))

    def _split_counts(self, n: int) -> list[int]:
        w = np.array(self.split_ratios, dtype=float) / sum(self.split_ratios)
        counts = np.floor(w * n).astype(int)
        for i in np.argsort(-(w * n - counts))[: n - counts.sum()]:
            counts[i] += 1
        return counts.tolist()

    def sequence_splits(self) -> list[str]:
        """Split name of every sequence (a seeded shuffle cut at the ratios)."""
        order = np.random.default_rng([self.seed, 99]).permutation(self.sequences)
        names = np.empty(self.sequences, dtype=object)
        start = 0
        for name, count in zip(dataset.SPLITS, self._split_counts(self.sequences), strict=True):
            names[order[start:start + count]] = name
            start += count
        return names.tolist()

    def split_part_types(self) -> dict[str, tuple[str, ...]]:
        """Part types per split: all of them, or (object-wise) disjoint subsets."""
        types = self.scene_config.part_types
        if self.split_mode == "sequence":
            return {s: types for s in dataset.SPLITS}
        order = [types[i] for i in np.random.default_rng([self.seed, 98]).permutation(len(types))]
        counts = [max(1, c) for c in self._split_counts(len(types))]
        counts[0] = len(types) - sum(counts[1:])
        out, start = {}, 0
        for name, count in zip(dataset.SPLITS, counts, strict=True):
            out[name] = tuple(order[start:start + count])
            start += count
        return out

    def seed_stream(self, sequence: int) -> dict:
        """Where a sequence's scene seed comes from: the stream of its split and its rank in that split.
        Two datasets made with one --seed share a split's stream, so no test (or val) sequence of one is
        ever a training sequence of another; trial seeds come from a stream of their own."""
        splits = self.sequence_splits()
        split = splits[sequence]
        return {"seed": self.seed, "split": split, "index": splits[:sequence].count(split)}

    def scene_seed(self, sequence: int) -> int:
        s = self.seed_stream(sequence)
        return split_scene_seed(s["seed"], s["split"], s["index"])


SPLIT_STREAMS = {"train": 1, "val": 2, "test": 3}  # four-word entropy: unlike trials' [seed, index]


def split_scene_seed(seed: int, split: str, index: int, redraw: int = 0) -> int:
    """Scene seed of the `index`-th sequence of `split` of a dataset made with `seed` (`redraw`: the how-many-th
    new draw after blow-ups, still of that split's stream)."""
    entropy = [seed, 0x5EED, SPLIT_STREAMS[split], index] + ([redraw] if redraw else [])
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


class _SequenceWriter:
    def __init__(self, spec: DatagenSpec, root: Path) -> None:
        self.spec, self.root = spec, root
        self.splits = spec.sequence_splits()
        self.split_types = spec.split_part_types()
        # One scene (and renderer) per distinct part-type set: a single one unless the split is object-wise.
        self.scenes = {t: make_scene(spec.scene_config.replace(part_types=t)) for t in set(self.split_types.values())}

    def write(self, sequence: int) -> int:
        split = self.splits[sequence]
        scene = self.scenes[self.split_types[split]]
        stream = self.spec.seed_stream(sequence)
        def warn(scene_seed, error):
            print(f"warning: sequence {sequence} (scene seed {scene_seed}): {error}; drawn again", file=sys.stderr)

        try:  # no frame of a blown-up scene, and no silent gap either
            scene_seed, redraw = scene.reset_drawing_again(
                lambda k: split_scene_seed(stream["seed"], stream["split"], stream["index"], k), warn)
        except SimulationInvalid as e:
            raise SimulationInvalid(f"sequence {sequence}: {e}; no frame of it is written") from None
        stream = {**stream, "redraw": redraw}
        m, d = scene.model, scene.data
        n_sub = max(1, int(round(FRAME_DT / m.opt.timestep)))
        for k in range(self.spec.frames_in(sequence)):
            if k:
                step_physics(m, d, n_sub, f"simulating sequence {sequence}")
            frame = scene.observe()
            labels = ground_truth(scene, frame, scene.camera)
            origin = {"scene_seed": scene_seed, "seed_stream": stream, "scene_key": scene_key(self.spec.scene,
                                                                                               scene.config)}
            dataset.write_frame(self.root, dataset.frame_id(sequence, k), frame, labels, sequence, split,
                                self.spec.float_depth, scene.camera, origin)
        return self.spec.frames_in(sequence)

    def close(self) -> None:
        for scene in self.scenes.values():
            scene.close()


_writer: _SequenceWriter | None = None
_writer_error: BaseException | None = None  # why this worker could not start (raised by its first task)


def _init(spec: DatagenSpec, root: Path) -> None:
    """Start a worker; a failure is kept and raised by its first task (an initializer that raises makes the
    pool start workers again and again, without end)."""
    global _writer, _writer_error
    os.environ.setdefault("LP_NUM_THREADS", "1")  # one llvmpipe thread per worker process
    try:
        _writer = _SequenceWriter(spec, root)
    except BaseException as e:  # handed on to the parent by _write
        _writer_error = e


def _write(sequence: int) -> int:
    if _writer_error is not None:
        raise _writer_error
    if sequence == _writer.spec.scene_config.fault.worker_exit:
        os._exit(3)  # fault injection (tests): this worker dies in the middle of its sequence
    return _writer.write(sequence)


def generate(spec: DatagenSpec, root: Path, workers: int = 1, resume: bool = False, progress: bool = True,
             backend: Backend = LOCAL, on_sequence=None) -> dict:
    """Write the dataset; returns counts and throughput (frames per second of this run).  backend: where the
    workers run (a sequence retried after its Ray worker died is recorded in root/retries.jsonl).
    on_sequence: called with the frame count of every sequence written, as it is written."""
    backend.start(workers)
    with run_lock(root), claimed(root, spec.to_dict(), resume, "dataset",
                                 lambda: any((root / "frames").glob("*.json"))), \
            write_fault(spec.scene_config.fault.enospc):
        dataset.make_dirs(root, spec.float_depth)
        return _generate(spec, root, workers, progress, backend, on_sequence)


def _written_counts(spec: DatagenSpec, root: Path, todo: list[int], workers: int, backend: Backend):
    """The frames written of each sequence of `todo`, as it is written: in this process, or by the workers."""
    if workers <= 1 and backend.in_process:
        writer = _SequenceWriter(spec, root)
        try:
            for s in todo:
                yield writer.write(s)
        finally:
            writer.close()
    elif todo:
        def retried(sequence: int, reason: str) -> None:
            append_row(root / "retries.jsonl", {"sequence": sequence, "reason": reason, "time": time.time()})

        yield from parallel(_write, todo, workers, _init, (spec, root), "sequence", backend, retried)


def _generate(spec: DatagenSpec, root: Path, workers: int, progress: bool, backend: Backend,
              on_sequence=None) -> dict:
    todo = [s for s in range(spec.sequences)
            if not all((root / "frames" / f"{dataset.frame_id(s, k)}.json").exists() for k in range(spec.frames_in(s)))]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=spec.frames, initial=spec.frames - sum(spec.frames_in(s) for s in todo), unit="frame",
                   desc=f"datagen {spec.scene}")
    t0, written = time.perf_counter(), 0
    try:
        with closing(_written_counts(spec, root, todo, workers, backend)) as counts:
            for n in counts:
                written += n
                if bar:
                    bar.update(n)
                if on_sequence:
                    on_sequence(n)
    finally:
        if bar:
            bar.close()
    seconds = time.perf_counter() - t0
    splits = {name: [] for name in dataset.SPLITS}
    for s, name in enumerate(spec.sequence_splits()):
        splits[name] += [dataset.frame_id(s, k) for k in range(spec.frames_in(s))]
    counts = {}
    for name, ids in splits.items():
        coco = dataset.export_coco(root, name, ids)
        dataset.export_cornell(root, name, coco)
        counts[name] = {"frames": len(ids), "annotations": len(coco["annotations"])}
    dataset.export_yolo(root, splits)
    write_json_atomic(root / "splits.json", splits)  # last: splits.json marks the dataset complete
    return {"frames": spec.frames, "written": written, "seconds": seconds,
            "frames_per_s": written / seconds if written else None, "splits": counts,
            "part_types": spec.split_part_types()}
