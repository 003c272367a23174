"""The bad-input corpus: every way a user can get a command wrong, in one parametrised test.

Each case must end with exit code 2 and exactly one line on stderr that starts with "binpick", names the
option or file (the case's needle) and says what is valid; no traceback, no Python warning, and no file
left behind (a refused run claims no folder).  Cases: every numeric option of every command out of range,
NaN, infinite, not a number or empty; every numeric scene option NaN, infinite or not a number; unknown
names of every kind; damaged and foreign files of every type binpick reads (including a malicious pickle
in a weights file); output paths that cannot be written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pickle
import shutil
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from meshes import hex_nut, write_parts_file

from binpick.experiments.cli import build_parser, main
from binpick.experiments.cli_options import Number
from binpick.experiments.datagen import DatagenSpec, generate
from binpick.sim.config import FaultConfig, RandomizationConfig, SceneConfig
from binpick.sim.sensor_config import SensorConfig

# ---- every numeric option of every command ---------------------------------------------------------------
PLACEHOLDERS = {"datagen": ["--out", "{tmp}/o"], "eval": ["--data", "{tmp}/d", "--out", "{tmp}/o"],
                "stats": ["{tmp}/d"], "measure": ["angles"], "train": ["--data", "{tmp}/d", "--out", "{tmp}/o"],
                "report": ["{tmp}/d"], "sweep": ["--scenes", "bin-v0", "--proposers", "oracle", "--out", "{tmp}/o"]}


def _numeric_options() -> list[tuple[str, str, Number]]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return [(command, action.option_strings[0], action.type) for command, parser in sub.choices.items()
            for action in parser._actions if isinstance(action.type, Number)]


def _bad_values(t: Number) -> list[str]:
    below, above = (t.low - 1, t.high + 1) if t.kind is int else (t.low - 0.1, t.high + 0.1)
    return [str(below), str(above), "nan", "inf", "abc", ""]


OPTION_CASES = {f"{command} {option}={value!r}": ([command, *PLACEHOLDERS.get(command, []), option, value],
                                                   f"argument {option}: ")
                for command, option, t in _numeric_options() for value in _bad_values(t)}


# ---- every numeric scene option (--set) --------------------------------------------------------------------
def _scene_fields(cls, prefix="") -> list[tuple[str, type]]:
    out = []
    for f in dataclasses.fields(cls):
        default = getattr(cls(), f.name)
        if dataclasses.is_dataclass(default):
            out += _scene_fields(type(default), f"{prefix}{f.name}.")
        elif isinstance(default, (int, float)) and not isinstance(default, bool):
            out.append((prefix + f.name, type(default)))
    return out


SET_CASES = {}
for name, kind in _scene_fields(SceneConfig):
    for value in (["nan", "inf", "-inf", "abc"] if kind is float else ["1.5", "abc", "-99999"]):
        SET_CASES[f"--set {name}={value}"] = (["trials", "--set", f"{name}={value}", "--out", "{tmp}/o"], name)

# ---- unknown names and malformed values ---------------------------------------------------------------------
NAME_CASES = {
    "unknown command": (["nope"], "invalid choice"),
    "unknown scene": (["trials", "--scene", "nope-v0"], "valid: bin-v0"),
    "unknown scene (datagen)": (["datagen", "--scene", "x", "--out", "{tmp}/o"], "valid: bin-v0"),
    "unknown scene (render)": (["render", "--scene", "x", "--out", "{tmp}/o"], "valid: bin-v0"),
    "unknown scene (calibrate)": (["calibrate", "--scene", "x"], "valid: bin-v0"),
    "unknown scene (gallery)": (["gallery", "--scenes", "bin-v0,x", "--out", "{tmp}/g.png"], "valid: bin-v0"),
    "unknown proposer": (["trials", "--proposer", "nope"], "valid: oracle"),
    "unknown proposer (eval)": (["eval", "--proposer", "nope", "--data", "{ds}", "--out", "{tmp}/o"],
                                "valid: oracle"),
    "plugin that does not import": (["trials", "--proposer", "no_such_module:Factory"], "does not import"),
    "plugin whose import fails": (["trials", "--proposer", "broken_plugin:Factory"], "needs a licence server"),
    "plugin not a path": (["trials", "--proposer", "a b:c"], "not a MODULE:FACTORY path"),
    "plugin attribute missing": (["trials", "--proposer", "bad_plugins:Nope"], "has no attribute Nope"),
    "plugin factory not callable": (["trials", "--proposer", "bad_plugins:NOT_CALLABLE"], "not a callable"),
    "plugin without propose": (["trials", "--proposer", "bad_plugins:no_propose"], "no propose() method"),
    "int8 without calibration": (["trials", "--proposer", "yolov8-n", "--proposer-set", "backend=onnx-int8"],
                                 "needs calibration=DATASET"),
    "int8 on no dataset": (["trials", "--proposer", "yolov8-n", "--proposer-set", "backend=onnx-int8",
                            "--proposer-set", "calibration=/no/such", "--out", "{tmp}/o"], "calibration=/no/such"),
    "terminal grasp unknown": (["trials", "--proposer", "yolov8-n", "--proposer-set", "terminals=ring"],
                               "unknown terminals='ring'; valid: blob, sleeve"),
    "terminal grasp off the mask stage": (["trials", "--proposer", "yolox-shrink", "--proposer-set",
                                           "terminals=sleeve"], "is for the mask grasp stage, not grasp=aspect"),
    "plugin option unknown": (["trials", "--proposer", "bad_plugins:WrongCandidates", "--proposer-set", "x=1"],
                              "has no option 'x'; valid: none"),
    "plugin returns no candidates": (["trials", "--proposer", "bad_plugins:WrongCandidates", "--trials", "1",
                                      "--no-progress", "--out", "{tmp}/o"], "not a list of"),
    "plugin for another tool": (["trials", "--scene", "bags-v0", "--proposer", "bad_plugins:FingersOnly",
                                 "--trials", "1", "--out", "{tmp}/o"], "this scene's tool is suction"),
    "unknown scene option": (["trials", "--set", "bogus=1"], "valid: workcell, robot, parts"),
    "unknown nested option": (["trials", "--set", "sensor.bogus=1"], "valid: sensor.model"),
    "option without value": (["trials", "--set", "parts"], "name=value"),
    "option without name": (["trials", "--set", "=3"], "name=value"),
    "fields of a plain option": (["trials", "--set", "light.x=0.5"], "light has no fields"),
    "a group set whole": (["trials", "--set", "randomize=1"], "randomize has fields"),
    "unknown sensor preset": (["trials", "--set", "sensor=kinect"], "valid: ideal, structured-light"),
    "unknown sensor model": (["trials", "--set", "sensor.model=kinect"], "valid: ideal, structured-light"),
    "unknown robot": (["trials", "--set", "robot=kuka"], "valid: ur5e"),
    "unknown workcell": (["trials", "--set", "workcell=moon"], "valid: tray"),
    "unknown part type": (["trials", "--set", "part_types=screw_M4x16,nut"], "unknown part type 'nut'"),
    "no part type": (["trials", "--set", "part_types=,"], "part_types must name"),
    "unknown camera pose": (["trials", "--set", "camera_pose=guess"], "camera_pose must be one of"),
    "unknown camera mount": (["trials", "--set", "camera_mount=head"], "camera_mount must be one of"),
    "belt on a tray": (["trials", "--set", "belt_speed=0.05"], "belt_speed needs a conveyor"),
    "occlusion of soft bags": (["trials", "--scene", "bags-v0", "--set", "occlusion=0.3"], "wash bags are soft"),
    "occlusion above 0.9": (["trials", "--set", "occlusion=0.95"], "occlusion must be 0-0.9"),
    "bad bool": (["trials", "--set", "pile=maybe"], "pile='maybe' is not a valid bool"),
    "tray size of one side": (["trials", "--set", "tray_size=0.2"], "tray_size must be two sides"),
    "bags with the jaco": (["trials", "--scene", "bags-v0", "--set", "robot=jaco"], "need robot=ur5e"),
    "unknown proposer option": (["trials", "--proposer-set", "colour=red"],
                                "proposer oracle has no option 'colour'; valid: noise_px, seed"),
    "option fixed by the name": (["trials", "--proposer", "yolox", "--proposer-set", "model=yolov8-n"],
                                 "model is fixed by the proposer's name"),
    "weights not a path": (["trials", "--proposer", "yolov8-n", "--proposer-set", "weights=123"], "weights"),
    "proposer option of another": (["trials", "--proposer", "classical", "--proposer-set", "noise_px=2"],
                                   "noise_px"),
    "oracle noise NaN": (["trials", "--proposer-set", "noise_px=nan", "--out", "{tmp}/o"], "noise_px"),
    "oracle noise negative": (["trials", "--proposer-set", "noise_px=-1", "--out", "{tmp}/o"], "noise_px"),
    "oracle noise infinite": (["trials", "--proposer-set", "noise_px=inf"], "noise_px must be 0-100 px"),
    "confidence NaN": (["trials", "--proposer", "yolov8-n", "--proposer-set", "conf=nan"], "conf must be in [0, 1)"),
    "NMS IoU above 1": (["trials", "--proposer", "yolov8-n", "--proposer-set", "iou=2"], "iou must be in (0, 1]"),
    "gate NaN": (["trials", "--proposer", "yolov8-n", "--proposer-set", "min_reliability=nan"], "min_reliability"),
    "msgd top 0": (["trials", "--proposer", "msgd", "--proposer-set", "top=0"], "top must be >= 1"),
    "privileged classical": (["trials", "--proposer", "classical", "--proposer-set", "privileged=true"],
                             "only the oracle"),
    "unknown backend": (["trials", "--proposer", "yolov8-n", "--proposer-set", "backend=tpu"], "valid: torch, onnx"),
    "unknown grasp stage": (["trials", "--proposer", "yolox-shrink", "--proposer-set", "grasp=claw"],
                            "valid: mask, aspect, suction"),
    "confidence above 1": (["trials", "--proposer", "yolov8-n", "--proposer-set", "min_confidence=2"],
                           "min_confidence"),
    "unknown model": (["train", "--model", "yolov9", "--data", "{ds}", "--out", "{tmp}/o"], "yolov9"),
    "soe switch not a bool": (["train", "--model", "soe-yolov8-n", "--data", "{ds}", "--out", "{tmp}/o",
                               "--soe-set", "fusion=maybe"], "expects true, false or a number"),
    "soe switch on plain yolo": (["train", "--model", "yolov8-n", "--data", "{ds}", "--out", "{tmp}/o",
                                  "--soe-set", "fusion=false"], "belong to the soe-yolov8 variant"),
    "negative S0 loss weight": (["train", "--model", "soe-yolov8-n", "--data", "{ds}", "--out", "{tmp}/o",
                                 "--soe-set", "lambda_grasp=-1"], "must be finite and >= 0"),
    "unknown soe switch": (["train", "--model", "soe-yolov8-n", "--data", "{ds}", "--out", "{tmp}/o", "--soe-set",
                            "p3=false"], "valid: boundary_attention"),
    "unknown msgd option": (["train", "--model", "msgd", "--data", "{ds}", "--out", "{tmp}/o", "--msgd-set",
                             "backgrund=false"], "unknown msgd option 'backgrund'"),
    "unknown split-by": (["train", "--model", "msgd", "--data", "{ds}", "--out", "{tmp}/o", "--folds", "5",
                          "--split-by", "scene"], "valid: image, object"),
    "folds on yolo": (["train", "--model", "yolov8-n", "--data", "{ds}", "--out", "{tmp}/o", "--folds", "5"],
                      "belong to --model msgd"),
    "one fold": (["train", "--model", "msgd", "--data", "{ds}", "--out", "{tmp}/o", "--folds", "1"], "--folds"),
    "fold beyond folds": (["train", "--model", "msgd", "--data", "{ds}", "--out", "{tmp}/o", "--folds", "3",
                           "--fold", "3"], "--fold must be 0-2"),
    "input size not WxH": (["train", "--data", "{ds}", "--out", "{tmp}/o", "--input-size", "416"], "WxH"),
    "input size not a multiple of 32": (["train", "--data", "{ds}", "--out", "{tmp}/o", "--input-size", "400x416"],
                                        "multiple of 32"),
    "input size on msgd": (["train", "--model", "msgd", "--data", "{ds}", "--out", "{tmp}/o", "--input-size",
                            "416x416"], "--input-size"),
    "imgsz not a multiple of 32": (["train", "--data", "{ds}", "--out", "{tmp}/o", "--imgsz", "100"],
                                   "--imgsz must be a multiple of 32"),
    "pairs above half the batch": (["train", "--data", "{ds}", "--out", "{tmp}/o", "--batch", "2", "--pairs", "2"],
                                   "--pairs must be"),
    "train on no dataset": (["train", "--data", "{tmp}/none", "--out", "{tmp}/o"], "not a binpick dataset"),
    "train on an unknown device": (["train", "--data", "{ds}", "--out", "{tmp}/o", "--device", "tpu"],
                                   "--device must be cpu, cuda or cuda:N, got 'tpu'"),
    "train on a GPU that is not there": (["train", "--model", "msgd", "--data", "{ds}", "--out", "{tmp}/o",
                                          "--device", "cuda:7"], "--device cuda:7: torch sees"),
    "seed study on an unknown device": (["seeds", "s0-seeds", "--out", "{tmp}/o", "--device", "gpu"],
                                        "--device must be cpu, cuda or cuda:N"),
    "unknown measurement": (["measure", "speed"], "valid: angles"),
    "anchors without data": (["measure", "anchors"], "needs --data"),
    "unknown split": (["eval", "--data", "{ds}", "--split", "holdout", "--out", "{tmp}/o"], "valid: train, val, test"),
    "unknown split mode": (["datagen", "--out", "{tmp}/o", "--split-mode", "random"], "valid: sequence, object"),
    "splits of two": (["datagen", "--out", "{tmp}/o", "--splits", "7:1"], "three non-negative"),
    "splits not numbers": (["datagen", "--out", "{tmp}/o", "--splits", "a:b:c"], "--splits expects three integers"),
    "splits all zero": (["datagen", "--out", "{tmp}/o", "--splits", "0:0:0"], "three non-negative"),
    "object split of one type": (["datagen", "--out", "{tmp}/o", "--split-mode", "object", "--set",
                                  "part_types=screw_M4x16"], "at least 3 part types"),
    "video beyond trials": (["trials", "--trials", "2", "--video", "3", "--out", "{tmp}/o"], "--video must be 0-2"),
    "soak with one worker": (["bench", "--soak", "5", "--workers", "1", "--out", "{tmp}/o"], "--workers"),
    "unknown table": (["report", "{tmp}", "--table", "nope"], "valid: scenes, runs, proposers, pairs, light, bits"),
    "unknown --by": (["report", "{tmp}", "--by", "colour"], "invalid choice"),
    "report of no folder": (["report", "{tmp}/none", "--table", "scenes"], "not a run folder"),
    "report without --out": (["report", "{tmp}"], "report needs --out"),
    "gallery of no scene": (["gallery", "--scenes", ",", "--out", "{tmp}/g.png"], "--scenes names no scene"),
    "gallery into a folder": (["gallery", "--out", "{tmp}"], "--out must be a .png file"),
    "jaco cannot reach the household start": (["trials", "--scene", "household-v0", "--set", "robot=jaco",
                                               "--trials", "1", "--out", "{tmp}/o", "--no-progress"],
                                              "cannot reach the start pose"),
    "eval of no dataset": (["eval", "--data", "{tmp}/none", "--out", "{tmp}/o"], "not a binpick dataset"),
    "stats of no dataset": (["stats", "{tmp}/none"], "not a binpick dataset"),
    "missing required option": (["datagen"], "--out"),
}


# ---- damaged and foreign files ------------------------------------------------------------------------------
def _trial_run(tmp: Path) -> tuple[Path, list[str]]:
    out = tmp / "run"
    argv = ["trials", "--trials", "1", "--set", "parts=2", "--set", "width=160", "--set", "height=120", "--out",
            str(out), "--no-progress"]
    assert main(argv) == 0
    return out, [*argv[:2], "2", *argv[3:], "--resume"]


def _rows_append(text: str):
    def make(ds, tmp):
        out, again = _trial_run(tmp)
        with open(out / "attempts.jsonl", "a") as f:
            f.write(text)
        return again
    return make


def _run_config(text: str):
    def make(ds, tmp):
        out, again = _trial_run(tmp)
        (out / "config.json").write_text(text)
        return again
    return make


def _dataset_file(rel: str, change):
    """Damage one file of the dataset copy (change(path)), then evaluate or make stats of it."""
    def make(ds, tmp):
        path = ds / rel.format(frame=sorted((ds / "frames").glob("*.json"))[0].stem,
                               test=json.loads((ds / "splits.json").read_text())["test"][0])
        change(path)
        command = ["stats", str(ds)] if rel.startswith("frames") else \
            ["eval", "--proposer", "classical", "--data", str(ds), "--split", "test", "--out", str(tmp / "e")]
        return command
    return make


def _write(text: str | bytes):
    return lambda p: p.write_bytes(text if isinstance(text, bytes) else text.encode())


def _truncate(p: Path) -> None:
    p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 3])


def _frame_without(key: str):
    def change(p: Path) -> None:
        rec = json.loads(p.read_text())
        rec.pop(key)
        p.write_text(json.dumps(rec))
    return change


def _weights(make_file):
    def make(ds, tmp):
        path = tmp / "w.pt"
        make_file(path)
        return ["trials", "--proposer", "yolov8-n", "--proposer-set", f"weights={path}", "--out", str(tmp / "o")]
    return make


def _shipped(edit):
    def make_file(path: Path) -> None:
        blob = torch.load("detector/weights/yolov8-n.pt", weights_only=True)
        edit(blob)
        torch.save(blob, path)
    return make_file


def _nan_weights(blob: dict) -> None:
    key = next(k for k, v in blob["state_dict"].items() if v.is_floating_point())
    blob["state_dict"][key] = torch.full_like(blob["state_dict"][key], float("nan"))


class _Payload:
    """Unpickled, it would write a marker file: a weights file must never run it."""

    def __reduce__(self):
        return (Path.write_text, (Path(os.environ["BINPICK_PWNED"]), "pwned"))


def _malicious(path: Path) -> None:
    with open(path, "wb") as f:
        pickle.dump({"format": "binpick-yolo-1", "config": _Payload(), "state_dict": {}}, f)


def _malicious_zip(path: Path) -> None:
    torch.save({"format": "binpick-yolo-1", "state_dict": {}}, path)
    with zipfile.ZipFile(path) as z:
        names = {n: z.read(n) for n in z.namelist()}
    pkl = next(n for n in names if n.endswith("data.pkl"))
    names[pkl] = pickle.dumps({"format": "binpick-yolo-1", "config": _Payload(), "state_dict": {}}, protocol=2)
    with zipfile.ZipFile(path, "w") as z:
        for n, data in names.items():
            z.writestr(n, data)


def _checkpoint(change):
    def make(ds, tmp):
        out = tmp / "t"
        args = ["train", "--model", "yolov8-n", "--data", str(ds), "--out", str(out), "--epochs", "1", "--iters", "1",
                "--batch", "2", "--imgsz", "64", "--val-frames", "1", "--no-progress"]
        assert main(args) == 0
        change(out / "last.pt")
        return [*args[:8], "2", *args[9:], "--resume"]
    return make


def _summary(text: str, name: str = "summary.json"):
    def make(ds, tmp):
        (tmp / "s").mkdir()
        (tmp / "s" / name).write_text(text)
        return ["report", str(tmp / "s"), "--out", str(tmp / "rep")]
    return make


def _before_csv(text: str):
    def make(ds, tmp):
        out, _ = _trial_run(tmp)
        (tmp / "before.csv").write_text(text)
        return ["report", str(out), "--table", "scenes", "--before", str(tmp / "before.csv")]
    return make


def _scene_file(text: str, command: str = "trials"):
    """A scene file of this text, run by `command` (trials, datagen, render, calibrate or scene show)."""
    def make(ds, tmp):
        path = tmp / "scene.toml"
        path.write_text(text)
        return ["scene", "show", str(path)] if command == "scene" else [command, "--scene", str(path)]
    return make


def _parts(mesh=None, units: str = "mm", text: str | None = None):
    """A parts file (with a mesh part of this mesh, or this text) given to trials."""
    def make(ds, tmp):
        if text is not None:
            path = tmp / "parts.toml"
            path.write_text(text)
        else:
            path = write_parts_file(tmp, mesh(), "bad_part", units=units)
        return ["trials", "--parts", str(path), "--set", "part_types=bad_part"]
    return make


def _open_nut():
    nut = hex_nut()
    nut.update_faces(np.arange(len(nut.faces)) != 0)  # one triangle gone: a hole
    return nut


def _flat_tetrahedron():
    """A closed surface around nothing: a tetrahedron with its four corners in one plane."""
    return trimesh.Trimesh([[0, 0, 0], [10, 0, 0], [0, 10, 0], [3, 3, 0]], [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
                           process=False)


def _sweep_spec(text: str):
    def make(ds, tmp):
        (tmp / "spec.toml").write_text(text)
        return ["sweep", str(tmp / "spec.toml"), "--out", str(tmp / "o")]
    return make


SWEEP = ["sweep", "--scenes", "bin-v0", "--proposers", "oracle", "--out", "{tmp}/o"]
RAY = ["trials", "--trials", "1", "--out", "{tmp}/o", "--backend", "ray"]
FILE_CASES = {
    "suite: unknown version": (["suite", "--version", "v0", "--out", "{tmp}/o"],
                               "unknown suite version 'v0'; valid: v1"),
    "suite: missing suite file": (["suite", "--suite-file", "{tmp}/none.toml", "--out", "{tmp}/o"], "none.toml"),
    "suite: suite file not TOML": (["suite", "--suite-file", "{file}", "--out", "{tmp}/o"], "not TOML"),
    "leaderboard: not a suite folder": (["leaderboard", "{tmp}/busy", "--out", "{tmp}/o"], "suite.json"),
    "ray: nothing listens at the address": ([*RAY, "--address", "127.0.0.9:6399"], "no Ray cluster answers there"),
    "ray: not an address": ([*RAY, "--address", "nowhere"], "give auto or HOST:PORT"),
    "ray: auto without a cluster": ([*RAY, "--address", "auto"], "no Ray cluster runs on this machine"),
    "unknown backend": (["trials", "--backend", "dask", "--out", "{tmp}/o"], "valid: local, ray"),
    "an address without ray": (["datagen", "--address", "auto", "--out", "{tmp}/o"], "--address is for --backend ray"),
    "sweep: grid key not a scene option": ([*SWEEP, "--grid", "lux=1,2"], "unknown scene option 'lux'"),
    "sweep: grid value out of range": ([*SWEEP, "--grid", "light=1.0,9"], "light must be between 0 and 4"),
    "sweep: empty grid": ([*SWEEP, "--grid", "light="], "--grid light: give values"),
    "sweep: grid without values": ([*SWEEP, "--grid", "light"], "--grid expects name=value"),
    "sweep: unknown scene": (["sweep", "--scenes", "moon-v0", "--proposers", "oracle", "--out", "{tmp}/o"],
                             "valid: bin-v0"),
    "sweep: unknown proposer": (["sweep", "--scenes", "bin-v0", "--proposers", "oracle,nope", "--out", "{tmp}/o"],
                                "unknown proposer 'nope'"),
    "sweep: nothing to sweep": (["sweep", "--out", "{tmp}/o"], "give a spec file, or --scenes and --proposers"),
    "sweep: spec and flags": (["sweep", "{tmp}/spec.toml", "--scenes", "bin-v0", "--out", "{tmp}/o"],
                              "not both"),
    "sweep spec: unknown key": (_sweep_spec('scenes = ["bin-v0"]\nproposers = ["oracle"]\nscene = 1\n'),
                                "unknown key 'scene'; valid: scenes"),
    "sweep spec: grid and conditions": (_sweep_spec('scenes = ["bin-v0"]\nproposers = ["oracle"]\n'
                                                    '[grid]\nlight = [1]\n[[condition]]\nname = "x"\n'),
                                        "either [grid] or [[condition]]"),
    "sweep spec: scenes not a list": (_sweep_spec('scenes = "bin-v0"\nproposers = ["oracle"]\n'),
                                      "scenes must be a list"),
    "sweep spec: condition without name": (_sweep_spec('scenes = ["bin-v0"]\nproposers = ["oracle"]\n'
                                                       "[[condition]]\nset = { light = 1 }\n"), "give name ="),
    "sweep spec: bad condition value": (_sweep_spec('scenes = ["bin-v0"]\nproposers = ["oracle"]\n'
                                                    '[[condition]]\nname = "dark"\nset = { light = -1 }\n'),
                                        "condition 'dark' on bin-v0: light must be between 0 and 4"),
    "sweep spec: missing": (["sweep", "{tmp}/none.toml", "--out", "{tmp}/o"], "none.toml: cannot be read"),
    "mesh part: not watertight": (_parts(_open_nut), "not watertight"),
    "mesh part: no volume": (_parts(_flat_tetrahedron), "no volume"),
    "mesh part: metres taken for mm": (_parts(hex_nut, units="m"), 'a file in millimetres needs units = "mm"'),
    "mesh part: a ball rolls": (_parts(lambda: trimesh.creation.icosphere(subdivisions=3, radius=5.0)),
                                "no stable resting pose"),
    "mesh part: unknown units": (_parts(hex_nut, units="furlong"), "units 'furlong' is not one of m, cm"),
    "mesh part: missing mesh": (_parts(text='[[part]]\nname = "x"\nmesh = "none.stl"\n'), "no such mesh file"),
    "mesh part: not a mesh": (_parts(text='[[part]]\nname = "x"\nmesh = "parts.toml"\n'), "not a mesh"),
    "parts file: unknown key": (_parts(text='[[part]]\nname = "x"\nmesh = "a.stl"\ncolour = 1\n'),
                                "unknown key 'colour'; valid: name, class, mesh"),
    "parts file: no parts": (_parts(text="title = 1\n"), "unknown key 'title'"),
    "parts file: mesh and standard": (_parts(text='[[part]]\nname = "x"\nmesh = "a.stl"\nstandard = "ISO 7089"\n'),
                                      "either mesh = FILE or standard"),
    "parts file: unknown standard": (_parts(text='[[part]]\nname = "x"\nstandard = "ISO 9999"\n'),
                                     "valid: ISO 4762, ISO 7089, ISO 2338"),
    "parts file: missing size": (_parts(text='[[part]]\nname = "x"\nstandard = "ISO 2338"\nd_mm = 3\n'),
                                 "missing length_mm"),
    "parts file: size not a number": (_parts(text='[[part]]\nname = "x"\nstandard = "ISO 2338"\nd_mm = "3"\n'
                                                  "length_mm = 16\n"), "d_mm = '3' is not a size in mm"),
    "parts file: bad class name": (_parts(text='[[part]]\nname = "x"\nclass = "Hex Nut"\nstandard = "ISO 2338"\n'
                                               "d_mm = 3\nlength_mm = 16\n"), "class name 'Hex Nut' must be"),
    "parts file: a built-in name": (_parts(text='[[part]]\nname = "pin_3x16"\nstandard = "ISO 2338"\nd_mm = 3.5\n'
                                                "length_mm = 16\n"), "'pin_3x16' is defined already"),
    "parts file: not TOML": (_parts(text="[[part\n"), "not TOML"),
    "parts file: missing": (["trials", "--parts", "{tmp}/none.toml"], "none.toml: cannot be read"),
    "scene file: unknown key": (_scene_file("partz = 3\n"), "unknown key 'partz'; valid: workcell"),
    "scene file: unknown nested key": (_scene_file("[sensor]\nnoise = 1\n"), "unknown key 'sensor.noise'"),
    "scene file: wrong type": (_scene_file('parts = "many"\n'), "parts = 'many' is not an integer"),
    "scene file: out of range": (_scene_file("parts = 400\n"), "parts must be between 1 and 40"),
    "scene file: nested out of range": (_scene_file("[sensor]\ndepth_noise = 9\n", "datagen"),
                                        "sensor.depth_noise must be 0-0.05"),
    "scene file: array expected": (_scene_file('part_types = "screw_M3x12"\n', "render"),
                                   "part_types = 'screw_M3x12' is not an array of strings"),
    "scene file: unknown part": (_scene_file('part_types = ["screw_M99"]\n'), "unknown part type 'screw_M99'"),
    "scene file: unknown base": (_scene_file('base = "moon-v0"\n', "scene"), "valid: bin-v0"),
    "scene file: unknown preset": (_scene_file('sensor = "kinect"\n', "calibrate"), "valid: ideal"),
    "scene file: table expected": (_scene_file("randomize = 3\n"), "randomize must be a table"),
    "scene file: bad id": (_scene_file('id = "a/b"\n'), "id = 'a/b' must be"),
    "scene file: not TOML": (_scene_file("parts = [\n"), "not TOML"),
    "scene file: missing": (["trials", "--scene", "{tmp}/none.toml"], "none.toml: cannot be read"),
    "scene file: bool for a number": (_scene_file("light = true\n"), "light = True is not a number"),
    "rows: a line without trial": (_rows_append('{"x": 1}\n'), "line 2 is not a trial row"),
    "rows: a line not JSON": (_rows_append("garbage\n"), "line 2 is not JSON"),
    "rows: a JSON list": (_rows_append("[1, 2]\n"), "line 2 is not a trial row"),
    "run config.json corrupt": (_run_config("{"), "config.json is corrupt"),
    "run config.json of another run": (_run_config('{"scene": "x"}'), "another config"),
    "run config.json a JSON list": (_run_config("[1]"), "config.json is not a trial run's config"),
    "splits.json corrupt": (_dataset_file("splits.json", _write("[")), "splits.json"),
    "splits.json not a mapping": (_dataset_file("splits.json", _write("[1]")), "splits.json"),
    "dataset config.json corrupt": (_dataset_file("config.json", _write("{")), "config.json"),
    "COCO {}": (_dataset_file("coco/test.json", _write("{}")), "is not a COCO file"),
    "COCO truncated": (_dataset_file("coco/test.json", _truncate), "test.json"),
    "frame without labels": (_dataset_file("frames/{frame}.json", _frame_without("labels")), "no labels"),
    "frame without K": (_dataset_file("frames/{frame}.json", _frame_without("K")), "is not a frame record (no K)"),
    "frame truncated": (_dataset_file("frames/{frame}.json", _truncate), "is corrupt"),
    "frame not JSON": (_dataset_file("frames/{frame}.json", _write("\x00\x01")), "is corrupt"),
    "frame not text": (_dataset_file("frames/{frame}.json", _write(b"\xff\xfe\x00")), "is corrupt (not text)"),
    "RGB image truncated": (_dataset_file("rgb/{test}.png", _truncate), "{test}.png"),
    "RGB image missing": (_dataset_file("rgb/{test}.png", Path.unlink), "{test}.png"),
    "depth image missing": (_dataset_file("depth/{test}.png", Path.unlink), "{test}.png"),
    "depth image of text": (_dataset_file("depth/{test}.png", _write("not a png")), "{test}.png"),
    "weights missing": (_weights(lambda p: None), "no weights at"),
    "weights of garbage": (_weights(_write(b"garbage")), "is not a readable weights file"),
    "weights truncated": (_weights(lambda p: (shutil.copyfile("detector/weights/yolov8-n.pt", p), _truncate(p))),
                          "is not a readable weights file"),
    "weights of another kind": (_weights(lambda p: shutil.copyfile("detector/weights/msgd.pt", p)),
                                "holds a binpick-msgd-1 network"),
    "weights of a foreign dict": (_weights(lambda p: torch.save({"model": 1}, p)), "not a binpick detector weights"),
    "weights of a tensor": (_weights(lambda p: torch.save(torch.zeros(3), p)), "not a binpick detector weights"),
    "weights without config": (_weights(lambda p: torch.save({"format": "binpick-yolo-1", "state_dict": {}}, p)),
                               "has no config"),
    "weights of NaN": (_weights(_shipped(_nan_weights)), "non-finite weights"),
    "weights without a variant": (_weights(_shipped(lambda b: b["config"].pop("variant"))), "names no variant"),
    "weights with an empty variant": (_weights(_shipped(lambda b: b["config"].update(variant=""))), "variant ''"),
    "weights not fitting their config": (_weights(_shipped(lambda b: b["state_dict"].popitem())),
                                         "does not fit its own config"),
    "weights: a malicious pickle": (_weights(_malicious), "is not a readable weights file"),
    "weights: a malicious pickle in a torch zip": (_weights(_malicious_zip), "is not a readable weights file"),
    "checkpoint corrupt": (_checkpoint(_write(b"garbage")), "last.pt is not a readable binpick checkpoint"),
    "checkpoint truncated": (_checkpoint(_truncate), "last.pt is not a readable binpick checkpoint"),
    "checkpoint of a weights file": (_checkpoint(lambda p: shutil.copyfile("detector/weights/yolov8-n.pt", p)),
                                     "last.pt is not a readable binpick checkpoint"),
    "summary {}": (_summary("{}"), "is not a trial summary"),
    "summary truncated": (_summary('{"scene": "bin'), "summary.json"),
    "metrics corrupt": (_summary("{", "metrics.json"), "metrics.json"),
    "--before CSV without columns": (_before_csv("a,b\n1,2\n"), "before.csv"),
    "--before CSV missing": (lambda ds, tmp: [*_before_csv("")(ds, tmp)[:-1], str(tmp / "none.csv")], "none.csv"),
}

# ---- output paths that cannot be written --------------------------------------------------------------------
OUTPUT_CASES = {
    "trials --out under a file": (["trials", "--trials", "1", "--out", "{file}/run"], "{file}"),
    "trials --out in /proc": (["trials", "--trials", "1", "--out", "/proc/binpick-out"], "/proc/binpick-out"),
    "datagen --out under a file": (["datagen", "--frames", "1", "--out", "{file}/d"], "{file}"),
    "eval --out under a file": (["eval", "--data", "{ds}", "--out", "{file}/e"], "{file}"),
    "stats --out under a file": (["stats", "{ds}", "--out", "{file}/s"], "{file}"),
    "report --out under a file": (lambda ds, tmp: ["report", str(_trial_run(tmp)[0]), "--out", str(tmp / "file" / "r")],
                                  "file"),
    "render --out under a file": (["render", "--out", "{file}/r"], "{file}"),
    "gallery --out under a file": (["gallery", "--scenes", "bin-v0", "--out", "{file}/g.png"], "{file}"),
    "measure --out under a file": (["measure", "angles", "--repeats", "1", "--out", "{file}/m.json"], "{file}"),
    "bench --out under a file": (["bench", "--soak", "1", "--out", "{file}/b"], "{file}"),
    "train --out under a file": (["train", "--data", "{ds}", "--out", "{file}/t", "--epochs", "1", "--iters", "1"],
                                 "{file}"),
    "trials --out is a file": (["trials", "--trials", "1", "--out", "{file}"], "{file}"),
    "datagen into a folder of other files": (["datagen", "--frames", "1", "--out", "{tmp}/busy"],
                                             "is not empty and holds no dataset"),
}

SLOW = {"jaco cannot reach the household start", "bench --out under a file"}
CASES = {**OPTION_CASES, **SET_CASES, **NAME_CASES, **FILE_CASES, **OUTPUT_CASES}


def test_the_corpus_has_its_size():
    """The issue asked for a corpus of about 200 bad inputs; it is larger, and every numeric option of every
    command is in it (a new option without bounds fails here)."""
    assert len(CASES) >= 200, len(CASES)
    assert len(OPTION_CASES) == 6 * len(_numeric_options())
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    unbounded = [f"{c} {a.option_strings[0]}" for c, p in sub.choices.items() for a in p._actions
                 if a.type in (int, float)]
    assert unbounded == []


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus") / "d"
    generate(DatagenSpec(scene="bin-v0", scene_config=SceneConfig(parts=2, width=160, height=120), frames=10, seed=2),
             root, progress=False)
    return root


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW else c for c in CASES])
def test_bad_input_is_one_line_and_exit_2(case, dataset, tmp_path, capfd, monkeypatch):
    argv, needle = CASES[case]
    ds = tmp_path / "d"
    shutil.copytree(dataset, ds)
    (tmp_path / "file").write_text("a file, not a folder")
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("someone's files")
    monkeypatch.setenv("BINPICK_PWNED", str(tmp_path / "pwned"))
    if callable(argv):
        argv = argv(ds, tmp_path)
    subs = {"{tmp}": str(tmp_path), "{ds}": str(ds), "{file}": str(tmp_path / "file")}
    if "{test}" in needle:
        subs["{test}"] = json.loads((ds / "splits.json").read_text())["test"][0]
    for key, value in subs.items():
        argv = [a.replace(key, value) for a in argv]
        needle = needle.replace(key, value)
    before = _files(tmp_path)
    capfd.readouterr()
    ignored = [f for f in warnings.filters if f[0] == "ignore"]  # what binpick silences on purpose stays silent
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # every other warning shows, even one an earlier case gave already
        warnings.filters[:0] = ignored
        code = main(argv)
    err = capfd.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("binpick"), err
    assert needle in lines[0] and "Traceback" not in err, err
    assert not [str(w.message) for w in caught]
    assert _files(tmp_path) == before, "a refused run left files"
    assert not (tmp_path / "o").exists(), "a refused run left its --out folder"
    assert not (tmp_path / "pwned").exists(), "a weights file ran code"


def test_a_few_cases_in_a_fresh_process_print_one_line(tmp_path):
    """No warning of torch or OpenCV slips out in a real process (in-process, they may have been given already)."""
    import subprocess
    import sys

    for argv in (["trials", "--trials", "0"], ["trials", "--set", "fovy=nan"],
                 ["trials", "--proposer", "yolov8-n", "--proposer-set", f"weights={tmp_path / 'none.pt'}"]):
        r = subprocess.run([sys.executable, "-m", "binpick.experiments.cli", *argv], capture_output=True, text=True,
                           timeout=120, env={**os.environ, "MUJOCO_GL": "egl"})
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_scene_option_groups_are_all_in_the_corpus():
    names = {n for n, _ in _scene_fields(SceneConfig)}
    for cls, prefix in ((SensorConfig, "sensor."), (RandomizationConfig, "randomize."), (FaultConfig, "fault.")):
        for f in dataclasses.fields(cls):
            if isinstance(getattr(cls(), f.name), (int, float)) and not isinstance(getattr(cls(), f.name), bool):
                assert prefix + f.name in names
