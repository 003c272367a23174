"""A user's part from a mesh file: a hex nut made here with trimesh, written as STL and declared in a parts
file, is picked by the oracle, labelled by datagen (COCO, YOLO, Cornell), drawn by render, weighs what its
mesh and density say, and is decomposed once (cached); a parameterised standard part sits beside it."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from meshes import hex_nut, write_parts_file

from binpick.controllers.start_pose import make_scene
from binpick.experiments.cli import main
from binpick.sim.catalog import part_type
from binpick.sim.classes import CLASS_NAMES
from binpick.sim.config import SceneConfig
from binpick.sim.mesh_parts import convex_pieces
from binpick.sim.part_files import load_part_file

NUT = "test_hex_nut_M8"


@pytest.fixture(scope="module")
def parts_file(tmp_path_factory) -> str:
    folder = tmp_path_factory.mktemp("parts")
    return write_parts_file(folder, hex_nut(), NUT, extra='\n[[part]]\nname = "test_washer_M12"\n'
                            'standard = "ISO 7089"\nd1_mm = 13.0\nd2_mm = 24.0\nh_mm = 2.5\n')


def _use(parts_file: str, *more: str) -> list[str]:
    return ["--parts", parts_file, "--set", f"part_types={NUT}", *more]


def test_the_oracle_picks_a_mesh_part(parts_file, tmp_path):
    out = tmp_path / "run"
    assert main(["trials", *_use(parts_file, "--set", "parts=6"), "--trials", "10", "--no-progress",
                 "--out", str(out)]) == 0
    rows = [json.loads(x) for x in (out / "attempts.jsonl").read_text().splitlines()]
    assert {r["target_type"] for r in rows} == {NUT}
    assert sum(r["success"] for r in rows) >= 9, [r["reason"] for r in rows]


def test_a_mesh_part_is_labelled_in_datagen(parts_file, tmp_path):
    out = tmp_path / "data"
    assert main(["datagen", *_use(parts_file, "--set", "parts=5"), "--frames", "2", "--splits", "1:0:1",
                 "--no-progress", "--out", str(out)]) == 0
    nut_id = CLASS_NAMES.index("hex_nut")
    annotations, categories = [], {}
    for split in ("train", "test"):
        coco = json.loads((out / "coco" / f"{split}.json").read_text())
        categories = {c["name"]: c["id"] for c in coco["categories"]}
        annotations += coco["annotations"]
    assert categories["hex_nut"] == nut_id + 1  # COCO ids are class ids + 1
    assert {a["category_id"] for a in annotations} == {nut_id + 1} and len(annotations) >= 8
    assert all(a["grasp_rects"] for a in annotations if not a.get("iscrowd"))
    yolo_classes = {int(line.split()[0]) for f in (out / "yolo" / "labels").rglob("*.txt")
                    for line in f.read_text().splitlines()}
    assert yolo_classes == {nut_id}
    assert f"{nut_id}: hex_nut" in (out / "yolo" / "data.yaml").read_text()
    assert list((out / "cornell").rglob("*cpos.txt"))


def test_a_mesh_part_is_drawn_by_render(parts_file, tmp_path):
    assert main(["render", *_use(parts_file, "--set", "parts=4"), "--out", str(tmp_path)]) == 0
    seg = cv2.imread(str(tmp_path / "bin-v0_seg.png"))
    colours = {tuple(c) for c in seg.reshape(-1, 3)} - {(0, 0, 0)}
    assert len(colours) >= 4  # every nut its own instance


def test_mass_and_inertia_come_from_the_mesh(parts_file):
    load_part_file(parts_file)
    nut = part_type(NUT)
    mesh = hex_nut()
    volume_m3 = mesh.volume * 1e-9
    assert nut.mass == pytest.approx(volume_m3 * 7850.0, rel=1e-6)
    assert nut.jaw == "across" and nut.grasp_width == pytest.approx(0.013)  # across the flats
    assert nut.height == pytest.approx(0.0065, abs=1e-6) and nut.rest == "flat"
    scene = make_scene(SceneConfig(part_files=(parts_file,), part_types=(NUT,), parts=2))
    try:
        scene.reset(0)
        body = scene.model.body("part0")
        assert float(body.mass[0]) == pytest.approx(nut.mass, rel=1e-6)
        assert sorted(body.inertia) == pytest.approx(sorted(nut.inertia[1]), rel=1e-4)
    finally:
        scene.close()


def test_the_convex_decomposition_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("BINPICK_CACHE", str(tmp_path))
    mesh = hex_nut(across_flats_mm=10.0, bore_mm=5.0)
    mesh.apply_scale(0.001)
    first = convex_pieces(mesh)
    cached = list((tmp_path / "coacd").glob("*.npz"))
    assert len(cached) == 1 and len(first) >= 2  # a nut is not convex: its bore needs several pieces
    again = convex_pieces(mesh)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))


def test_a_standard_part_from_the_file(parts_file):
    load_part_file(parts_file)
    washer = part_type("test_washer_M12")
    assert (washer.standard, washer.class_name, washer.jaw) == ("ISO 7089", "washer", "free")
    assert washer.grasp_width == pytest.approx(0.024) and washer.height == pytest.approx(0.0025)
