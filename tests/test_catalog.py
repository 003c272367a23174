import math

import pytest

from binpick.sim.catalog import (
    BITS,
    CATALOG,
    CLASS_NAMES,
    DIN_471,
    HEX_ACROSS_FLATS_MM,
    ISO_2338,
    ISO_4762,
    ISO_7089,
    TERMINALS,
    part_type,
)
from binpick.sim.classes import BIT_PICK
from binpick.sim.materials import material
from binpick.sim.parts import PartType, Primitive


def _inner_radius(pt: PartType) -> float:
    return min(math.hypot(p.pos[0], p.pos[1]) - p.size[0] for p in pt.primitives)


def test_screw_dimensions_follow_iso_4762():
    for size, (d, dk, k) in ISO_4762.items():
        pts = [t for t in CATALOG.values() if t.name.startswith(f"screw_{size}x")]
        assert pts, size
        for pt in pts:
            head, shank = pt.primitives
            assert head.size[0] * 2000 == pytest.approx(dk)
            assert head.size[1] * 2000 == pytest.approx(k)
            assert shank.size[0] * 2000 == pytest.approx(d)
            assert pt.grasp_width * 1000 == pytest.approx(dk)


def test_washer_keeps_its_hole_and_iso_7089_sizes():
    for name in ("washer_M6", "washer_M8", "washer_M10"):
        pt = part_type(name)
        d1, d2, h = ISO_7089[name.split("_")[1]]
        assert _inner_radius(pt) * 2000 == pytest.approx(d1, abs=0.05)  # the hole exists in the collision model
        assert pt.grasp_width * 1000 == pytest.approx(d2)
        assert pt.height * 1000 == pytest.approx(h)
        ring_volume = math.pi / 4 * (d2**2 - d1**2) * h * 1e-9
        assert pt.mass == pytest.approx(ring_volume * material("bright_steel").density, rel=0.01)


def test_pin_dimensions_follow_iso_2338():
    for size, (d, length) in ISO_2338.items():
        pt = part_type(f"pin_{size}")
        assert pt.grasp_width * 1000 == pytest.approx(d)
        lo, hi = pt.rest_extents()
        assert (hi[0] - lo[0]) * 1000 == pytest.approx(length)  # lying on its side, along x
        assert pt.height * 1000 == pytest.approx(d)


def test_retaining_rings_follow_din_471_and_are_split():
    for size, (s, d3, outer) in DIN_471.items():
        pt = part_type(f"clip_DIN471_{size}")
        assert pt.height * 1000 == pytest.approx(s)
        assert _inner_radius(pt) * 2000 == pytest.approx(d3, abs=0.05)
        assert len(pt.primitives) == 15  # 16 segments, one left out for the gap
        assert pt.grasp_width * 1000 == pytest.approx(outer)


def test_terminals_have_the_stud_hole_and_sleeve_of_their_size():
    for stud, (hole, outer, s, sleeve_d, _, total) in TERMINALS.items():
        ring = part_type(f"ring_terminal_{stud}")
        assert ring.grasp_width * 1000 == pytest.approx(sleeve_d)
        eye = [p for p in ring.primitives if p.kind == "box" and abs(p.pos[2] - s / 2000) < 1e-9][:12]
        assert min(math.hypot(p.pos[0], p.pos[1]) - p.size[0] for p in eye) * 2000 == pytest.approx(hole, abs=0.05)
        lo, hi = ring.rest_extents()
        assert (hi[0] - lo[0]) * 1000 == pytest.approx(total + outer / 2)  # eye centre to sleeve end = total
        fork = part_type(f"fork_terminal_{stud}")
        prongs = fork.primitives[:2]
        gap = (prongs[0].pos[1] - prongs[0].size[1]) - (prongs[1].pos[1] + prongs[1].size[1])
        assert gap * 1000 == pytest.approx(hole)  # the stud slot is open


def test_bits_share_the_quarter_inch_hex_shank_and_differ_by_head_and_length():
    shapes = set()
    for kind, (total, tip_kind, tip_d, tip_l) in BITS.items():
        pt = part_type(f"bit_{kind}")
        shank = pt.primitives[0]
        assert shank.kind == "hexprism"
        assert shank.size[0] * math.sqrt(3) * 1000 == pytest.approx(HEX_ACROSS_FLATS_MM)  # across flats
        lo, hi = pt.rest_extents()
        assert (hi[0] - lo[0]) * 1000 == pytest.approx(total)
        assert pt.height * 1000 == pytest.approx(HEX_ACROSS_FLATS_MM)  # resting on a flat
        assert pt.pick == (kind in BIT_PICK)
        shapes.add((total, tip_kind, tip_d, tip_l))
    assert len(shapes) == 12 and sum(part_type(f"bit_{b}").pick for b in BITS) == 6


def test_every_type_is_valid_and_classes_are_listed():
    for pt in CATALOG.values():
        assert pt.class_name in CLASS_NAMES
        assert pt.mass > 0 and pt.collision_density > 0
        assert pt.visual_mesh().vertices.shape[1] == 3
    assert CLASS_NAMES[:3] == ["screw", "washer", "pin"]  # the shipped S0 weights rely on these ids


def test_unknown_part_names_valid_choices():
    with pytest.raises(ValueError, match="valid: .*screw_M3x12"):
        part_type("screw_M99")


def test_bad_part_definitions_are_refused():
    prim = Primitive(kind="cylinder", size=(0.002, 0.005), pos=(0, 0, 0.005))
    with pytest.raises(ValueError, match="rest"):
        PartType(name="x", standard="-", class_name="pin", primitives=(prim,), rest="sideways", jaw="across",
                 grasp_point=(0, 0, 0), grasp_width=0.004, material="bright_steel")
    with pytest.raises(ValueError, match="unknown material"):
        PartType(name="x", standard="-", class_name="pin", primitives=(prim,), rest="side", jaw="across",
                 grasp_point=(0, 0, 0), grasp_width=0.004, material="unobtainium")
    with pytest.raises(ValueError, match="kind"):
        Primitive(kind="sphere", size=(0.01,), pos=(0, 0, 0))
