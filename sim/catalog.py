"""Part catalog: industrial small parts, screwdriver bits and household objects with real sizes.

Sizes follow the named standards (tables below, millimetres as printed in them);
where no standard exists (bits' tips, household objects) the source is a typical
product and says so.  Holes and slots are real in the collision model: rings are
built of boxes.  Units in the part types: metres and kilograms.
"""

from __future__ import annotations

import math

from binpick.sim.classes import BIT_PICK, BIT_TYPES, CLASS_NAMES, HOUSEHOLD_TYPES, class_id, register_class
from binpick.sim.errors import ConfigError
from binpick.sim.parts import PartType, Primitive, quat_about

__all__ = ["CATALOG", "CLASS_NAMES", "PartType", "class_id", "part_type"]

# ISO 4762 socket head cap screws: d, head diameter dk, head height k (mm).
ISO_4762 = {"M3": (3.0, 5.5, 3.0), "M4": (4.0, 7.0, 4.0), "M5": (5.0, 8.5, 5.0), "M6": (6.0, 10.0, 6.0)}
# ISO 7089 plain washers: inner d1, outer d2, thickness h (mm).
ISO_7089 = {"M5": (5.3, 10.0, 1.0), "M6": (6.4, 12.0, 1.6), "M8": (8.4, 16.0, 1.6), "M10": (10.5, 20.0, 2.0)}
# ISO 2338 parallel dowel pins: d, l (mm).
ISO_2338 = {"3x16": (3.0, 16.0), "4x20": (4.0, 20.0), "6x24": (6.0, 24.0)}
# DIN 471 external retaining rings (shaft d1): thickness s, free inner diameter d3, outer diameter (mm).
DIN_471 = {"12": (1.0, 11.0, 17.4), "16": (1.0, 14.7, 22.0)}
# DIN 46234 ring terminals / DIN 46237-style insulated fork terminals for M4 and M5 studs, 1.5 mm^2:
# stud hole d2, ring outer b, tongue thickness s, insulation sleeve diameter and length, total length (mm).
TERMINALS = {"M4": (4.3, 8.0, 0.8, 4.6, 10.0, 21.0), "M5": (5.3, 9.5, 0.8, 4.6, 10.0, 23.0)}
# Steel angle brackets (a typical catalogue part): leg length, width, thickness (mm).
L_BRACKETS = {"20x20x15": (20.0, 15.0, 2.0), "25x25x17": (25.0, 17.0, 2.5)}
# Gear sleeves (spur-gear bushings, typical module-0.5 brass parts): bore, root diameter, tip diameter,
# length, teeth (mm, count).
GEAR_SLEEVES = {"z20": (6.0, 9.0, 11.0, 8.0, 20), "z24": (8.0, 11.0, 13.0, 10.0, 24)}
# Wire-to-board connector housings at 2.54 mm pitch: pins, length, width, height (mm).
CONNECTORS = {"2p": (2, 7.6, 5.8, 6.0), "4p": (4, 12.7, 5.8, 6.0)}
# 1/4-inch hex-shank screwdriver bits (ISO 1173 form C 6.3): shank across flats 6.35 mm.  Per type:
# total length, tip kind, tip diameter at its root, tip length (mm).  Tip kinds: "ph" (Phillips,
# tapered), "neck" (torsion neck with a cylindrical nose), "slot" (flat blade).
HEX_ACROSS_FLATS_MM = 6.35
BITS = {
    "PH2": (25.0, "ph", 5.0, 7.0), "PH2L": (50.0, "ph", 5.0, 7.0),
    "PH3": (25.0, "ph", 6.0, 8.0), "PH3L": (50.0, "ph", 6.0, 8.0),
    "CIC8": (30.0, "neck", 4.0, 8.0), "CIC10": (30.0, "neck", 4.0, 10.0),
    "1s": (16.0, "slot", 3.0, 4.0), "2s": (16.0, "slot", 4.0, 4.0), "3s": (16.0, "slot", 5.5, 4.0),
    "7s": (16.0, "slot", 6.5, 4.0), "PH1s": (16.0, "ph", 4.0, 5.0), "PH2s": (16.0, "ph", 5.0, 6.0),
}
# Wash bags (mesh laundry bags holding a load): length, width, height (m), mass (kg).
WASH_BAGS = {"S": (0.11, 0.08, 0.04, 0.18), "M": (0.13, 0.09, 0.045, 0.25)}
RING_SEGMENTS = 12
MM = 1e-3


def ring(inner: float, outer: float, thickness: float, z0: float = 0.0, segments: int = RING_SEGMENTS,
         gap_segments: int = 0, centre=(0.0, 0.0)) -> tuple[Primitive, ...]:
    """An annulus about +z as `segments` boxes (leaving out `gap_segments` for a split ring), metres."""
    r_mid, width = (inner + outer) / 2, outer - inner
    half_chord = outer * math.tan(math.pi / segments)  # no gaps at the rim
    out = []
    for i in range(gap_segments, segments):
        yaw = 2 * math.pi * i / segments
        out.append(Primitive(kind="box", size=(width / 2, half_chord, thickness / 2),
                             pos=(centre[0] + r_mid * math.cos(yaw), centre[1] + r_mid * math.sin(yaw),
                                  z0 + thickness / 2), quat=quat_about("z", yaw)))
    return tuple(out)


def annulus(inner: float, outer: float, thickness: float, z0: float = 0.0) -> Primitive:
    """A round annulus about +z for drawing (rings collide as boxes), metres."""
    return Primitive(kind="annulus", size=(inner, outer, thickness / 2), pos=(0.0, 0.0, z0 + thickness / 2))


def _cylinder(radius: float, z0: float, z1: float) -> Primitive:
    return Primitive(kind="cylinder", size=(radius, (z1 - z0) / 2), pos=(0.0, 0.0, (z0 + z1) / 2))


def _box(lo, hi) -> Primitive:
    return Primitive(kind="box", size=tuple((b - a) / 2 for a, b in zip(lo, hi, strict=False)),
                     pos=tuple((a + b) / 2 for a, b in zip(lo, hi, strict=False)))


def _axial_grasp_z(primitives) -> float:
    """Centre of volume along +z of stacked axial primitives (the balance point)."""
    return sum(p.volume * p.pos[2] for p in primitives) / sum(p.volume for p in primitives)


def iso_4762_screw(name: str, d_mm: float, dk_mm: float, k_mm: float, length_mm: float,
                   material: str = "black_oxide_steel", class_name: str = "screw") -> PartType:
    """An ISO 4762 socket head cap screw of these dimensions (mm: thread d, head diameter dk, head height k,
    length); head from z = 0 to k, shank from k to k + length."""
    d, dk, k = (x * MM for x in (d_mm, dk_mm, k_mm))
    prims = (_cylinder(dk / 2, 0.0, k), _cylinder(d / 2, k, k + length_mm * MM))
    return PartType(name=name, standard="ISO 4762", class_name=class_name, primitives=prims,
                    rest="side", jaw="across", grasp_point=(0.0, 0.0, _axial_grasp_z(prims)), grasp_width=dk,
                    material=material)


def iso_7089_washer(name: str, d1_mm: float, d2_mm: float, h_mm: float, material: str = "bright_steel",
                    class_name: str = "washer") -> PartType:
    """An ISO 7089 plain washer (mm: inner d1, outer d2, thickness h) as a ring of boxes (the hole is real in
    the collision model)."""
    d1, d2, h = (x * MM for x in (d1_mm, d2_mm, h_mm))
    return PartType(name=name, standard="ISO 7089", class_name=class_name,
                    primitives=ring(d1 / 2, d2 / 2, h), rest="upright", jaw="free", grasp_point=(0.0, 0.0, h / 2),
                    grasp_width=d2, material=material, solid_volume=math.pi / 4 * (d2**2 - d1**2) * h,
                    extra_visuals=(annulus(d1 / 2, d2 / 2, h),), draw_collision=False)


def iso_2338_pin(name: str, d_mm: float, length_mm: float, material: str = "bright_steel",
                 class_name: str = "pin") -> PartType:
    """An ISO 2338 parallel dowel pin (mm: d, length), a cylinder from z = 0 to l."""
    d, length = d_mm * MM, length_mm * MM
    return PartType(name=name, standard="ISO 2338", class_name=class_name,
                    primitives=(_cylinder(d / 2, 0.0, length),), rest="side", jaw="across",
                    grasp_point=(0.0, 0.0, length / 2), grasp_width=d, material=material)


STANDARD_PARTS = {"ISO 4762": iso_4762_screw, "ISO 7089": iso_7089_washer, "ISO 2338": iso_2338_pin}
"""The parameterised standard parts a parts file may declare, by standard."""


def socket_head_screw(size: str, length_mm: float) -> PartType:
    """ISO 4762 screw of a tabled size."""
    return iso_4762_screw(f"screw_{size}x{length_mm:g}", *ISO_4762[size], length_mm)


def plain_washer(size: str) -> PartType:
    """ISO 7089 washer of a tabled size."""
    return iso_7089_washer(f"washer_{size}", *ISO_7089[size])


def dowel_pin(size: str) -> PartType:
    """ISO 2338 pin of a tabled size."""
    return iso_2338_pin(f"pin_{size}", *ISO_2338[size])


def retaining_ring(size: str) -> PartType:
    """DIN 471 circlip: a split ring (one segment of 16 left out for the gap)."""
    s, d3, outer = (x * MM for x in DIN_471[size])
    segments = 16
    prims = ring(d3 / 2, outer / 2, s, segments=segments, gap_segments=1)  # drawn as its boxes: the gap shows
    volume = math.pi / 4 * (outer**2 - d3**2) * s * (segments - 1) / segments
    return PartType(name=f"clip_DIN471_{size}", standard="DIN 471", class_name="spring_clip", primitives=prims,
                    rest="upright", jaw="free", grasp_point=(0.0, 0.0, s / 2), grasp_width=outer,
                    material="spring_steel", solid_volume=volume)


def _terminal(stud: str, fork: bool) -> PartType:
    """Insulated ring or fork terminal lying flat: eye at the origin, sleeve along +x (grasped)."""
    hole, outer, s, sleeve_d, sleeve_l, total = (x * MM for x in TERMINALS[stud])
    if fork:  # two prongs either side of the stud slot, open towards -x
        prong = (outer - hole) / 2
        eye = (_box((-outer / 2, hole / 2, 0.0), (outer / 2, outer / 2, s)),
               _box((-outer / 2, -outer / 2, 0.0), (outer / 2, -hole / 2, s)))
        eye_volume = 2 * prong * outer * s
    else:
        eye = ring(hole / 2, outer / 2, s)
        eye_volume = math.pi / 4 * (outer**2 - hole**2) * s
    x_sleeve = total - sleeve_l
    tongue = _box((outer / 2 - 0.5 * MM, -2.5 * MM, 0.0), (x_sleeve, 2.5 * MM, s))
    r = sleeve_d / 2
    sleeve = Primitive(kind="cylinder", size=(r, sleeve_l / 2), pos=(x_sleeve + sleeve_l / 2, 0.0, r),
                       quat=quat_about("y", math.pi / 2))
    name = "fork_terminal" if fork else "ring_terminal"
    metal = eye_volume + tongue.volume
    sleeve_mass = (sleeve.volume * 0.5) * 1400.0 + sleeve.volume * 0.2 * 8900.0  # PVC shell + copper barrel
    return PartType(name=f"{name}_{stud}", standard="DIN 46234 / DIN 46237", class_name=name,
                    primitives=(*eye, tongue, sleeve), rest="flat", jaw="across",
                    grasp_point=(x_sleeve + sleeve_l / 2, 0.0, r), grasp_width=sleeve_d, material="red_pvc",
                    mass_kg=metal * 8900.0 + sleeve_mass, solid_volume=metal + sleeve.volume)


def l_bracket(size: str) -> PartType:
    """Steel angle bracket: one leg flat on the table (+x), one standing (grasped across its thickness)."""
    leg, width, t = (x * MM for x in L_BRACKETS[size])
    flat = _box((0.0, -width / 2, 0.0), (leg, width / 2, t))
    standing = _box((0.0, -width / 2, t), (t, width / 2, leg))
    return PartType(name=f"l_bracket_{size}", standard="catalogue angle bracket", class_name="l_bracket",
                    primitives=(flat, standing), rest="flat", jaw="along",
                    grasp_point=(t / 2, 0.0, (t + leg) / 2 + 0.25 * leg), grasp_width=t, material="bright_steel")


def gear_sleeve(size: str) -> PartType:
    """Brass spur-gear sleeve standing on its face; teeth are drawn, the collision ring is the tip circle."""
    bore, root, tip, length, teeth = GEAR_SLEEVES[size]
    bore, root, tip, length = (x * MM for x in (bore, root, tip, length))
    prims = ring(bore / 2, tip / 2, length, segments=16)
    tooth_w = math.pi * root / teeth / 2
    teeth_vis = tuple(
        Primitive(kind="box", size=((tip - root) / 4, tooth_w / 2, length / 2),
                  pos=((root + tip) / 4 * math.cos(a), (root + tip) / 4 * math.sin(a), length / 2),
                  quat=quat_about("z", a))
        for a in (2 * math.pi * i / teeth for i in range(teeth)))
    volume = math.pi / 4 * (root**2 - bore**2) * length + teeth * tooth_w * (tip - root) / 2 * length
    return PartType(name=f"gear_sleeve_{size}", standard="module 0.5 spur gear", class_name="gear_sleeve",
                    primitives=prims, rest="upright", jaw="free", grasp_point=(0.0, 0.0, length / 2),
                    grasp_width=tip, material="brass", solid_volume=volume,
                    extra_visuals=(annulus(bore / 2, root / 2, length), *teeth_vis), draw_collision=False)


def connector(size: str) -> PartType:
    """Wire-to-board connector housing lying on its side: a box with its pin openings drawn."""
    pins, length, width, height = CONNECTORS[size]
    length, width, height = (x * MM for x in (length, width, height))
    body = _box((-length / 2, -width / 2, 0.0), (length / 2, width / 2, height))
    pitch = 2.54 * MM
    openings = tuple(_box(((i - (pins - 1) / 2) * pitch - 0.5 * MM, -1.0 * MM, height),
                          ((i - (pins - 1) / 2) * pitch + 0.5 * MM, 1.0 * MM, height + 0.2 * MM))
                     for i in range(pins))
    return PartType(name=f"connector_{size}", standard="2.54 mm wire-to-board housing", class_name="connector",
                    primitives=(body,), rest="flat", jaw="across", grasp_point=(0.0, 0.0, height / 2),
                    grasp_width=width, material="white_plastic", mass_kg=body.volume * 0.45 * 1140.0,
                    extra_visuals=openings)


def screwdriver_bit(kind: str) -> PartType:
    """A 1/4-inch hex-shank bit along +z: shank from z = 0, the tip at the +z end."""
    total, tip_kind, tip_d, tip_l = BITS[kind]
    total, tip_d, tip_l = total * MM, tip_d * MM, tip_l * MM
    corner_r = HEX_ACROSS_FLATS_MM * MM / math.sqrt(3.0)
    shank_l = total - tip_l
    shank = Primitive(kind="hexprism", size=(corner_r, shank_l / 2), pos=(0.0, 0.0, shank_l / 2))
    if tip_kind == "ph":  # tapered: two steps of the cone
        tip = (_cylinder(tip_d / 2, shank_l, shank_l + tip_l / 2),
               _cylinder(tip_d / 4, shank_l + tip_l / 2, total))
    elif tip_kind == "neck":
        tip = (_cylinder(tip_d / 2 * 0.75, shank_l, total - 2 * MM), _cylinder(tip_d / 2, total - 2 * MM, total))
    else:  # flat blade
        tip = (_cylinder(2.0 * MM, shank_l, shank_l + tip_l / 2),
               Primitive(kind="box", size=(0.4 * MM, tip_d / 2, tip_l / 4), pos=(0.0, 0.0, total - tip_l / 4)))
    prims = (shank, *tip)
    return PartType(name=f"bit_{kind}", standard="ISO 1173 C6.3 hex shank", class_name=f"bit_{kind}",
                    primitives=prims, rest="side", jaw="across", grasp_point=(0.0, 0.0, _axial_grasp_z(prims)),
                    grasp_width=2 * corner_r, material="chrome_vanadium", pick=kind in BIT_PICK)


def household_objects() -> tuple[PartType, ...]:
    """S1's six household objects at typical product sizes and masses."""
    return (
        PartType(name="tissue_pack", standard="pocket tissue pack 105x52x24 mm, 22 g", class_name="tissue_pack",
                 primitives=(_box((-0.0525, -0.026, 0.0), (0.0525, 0.026, 0.024)),), rest="flat", jaw="across",
                 grasp_point=(0.0, 0.0, 0.012), grasp_width=0.052, material="paper", mass_kg=0.022),
        PartType(name="cup", standard="paper cup 62 mm x 80 mm, 12 g", class_name="cup",
                 primitives=(_cylinder(0.026, 0.0, 0.004), _cylinder(0.031, 0.004, 0.080)), rest="upright",
                 jaw="free", grasp_point=(0.0, 0.0, 0.068), grasp_width=0.062, material="paper", mass_kg=0.012),
        PartType(name="stick", standard="wooden stick 9 mm x 150 mm, 6 g", class_name="stick",
                 primitives=(_cylinder(0.0045, 0.0, 0.150),), rest="side", jaw="across",
                 grasp_point=(0.0, 0.0, 0.075), grasp_width=0.009, material="wood", mass_kg=0.006),
        PartType(name="glue_tube", standard="glue stick 25 mm x 95 mm, 40 g", class_name="glue_tube",
                 primitives=(_cylinder(0.0125, 0.0, 0.075), _cylinder(0.0135, 0.075, 0.095)), rest="side",
                 jaw="across", grasp_point=(0.0, 0.0, 0.045), grasp_width=0.027, material="white_plastic",
                 mass_kg=0.040),
        PartType(name="cream_jar", standard="cosmetic jar 56 mm x 42 mm, 90 g", class_name="cream_jar",
                 primitives=(_cylinder(0.028, 0.0, 0.030), _cylinder(0.0285, 0.030, 0.042)), rest="upright",
                 jaw="free", grasp_point=(0.0, 0.0, 0.030), grasp_width=0.057, material="coloured_plastic",
                 mass_kg=0.090),
        PartType(name="cola_can", standard="330 ml can 66 mm x 115 mm, 350 g", class_name="cola_can",
                 primitives=(_cylinder(0.029, 0.0, 0.006), _cylinder(0.033, 0.006, 0.115)), rest="upright",
                 jaw="free", grasp_point=(0.0, 0.0, 0.100), grasp_width=0.066, material="aluminium",
                 mass_kg=0.350),
    )


def wash_bag(size: str) -> PartType:
    """S2's wash bag: a soft mesh-fabric bag of laundry (a flex), picked by suction."""
    length, width, height, mass = WASH_BAGS[size]
    return PartType(name=f"wash_bag_{size}", standard="laundry wash bag (typical)", class_name="wash_bag",
                    primitives=(_box((-length / 2, -width / 2, -height / 2), (length / 2, width / 2, height / 2)),),
                    rest="flat", jaw="across", grasp_point=(0.0, 0.0, 0.0), grasp_width=width,
                    material="mesh_fabric", mass_kg=mass, tool="suction", deformable=True)


def _build_catalog() -> dict[str, PartType]:
    types = [
        socket_head_screw("M3", 12), socket_head_screw("M4", 16), socket_head_screw("M5", 20),
        socket_head_screw("M6", 20),
        *(plain_washer(s) for s in ("M6", "M8", "M10")),
        *(dowel_pin(s) for s in ISO_2338),
        *(retaining_ring(s) for s in DIN_471),
        *(_terminal(s, fork=False) for s in TERMINALS), *(_terminal(s, fork=True) for s in TERMINALS),
        *(l_bracket(s) for s in L_BRACKETS),
        *(gear_sleeve(s) for s in GEAR_SLEEVES),
        *(connector(s) for s in CONNECTORS),
        *(screwdriver_bit(b) for b in BITS),
        *household_objects(),
        *(wash_bag(s) for s in WASH_BAGS),
    ]
    for t in types:
        if t.class_name not in CLASS_NAMES:
            raise ConfigError(f"part type {t.name!r}: class {t.class_name!r} is not one of CLASS_NAMES")
    return {t.name: t for t in types}


CATALOG: dict[str, PartType] = _build_catalog()
"""Every part type by name."""

S0_TYPES: tuple[str, ...] = tuple(n for n, t in CATALOG.items()
                                  if not (t.class_name.startswith("bit_") or t.class_name in HOUSEHOLD_TYPES
                                          or t.deformable))
"""The small industrial parts of S0 (screws to connectors)."""
BIT_NAMES: tuple[str, ...] = tuple(f"bit_{b}" for b in BIT_TYPES)


def register_part_type(pt: PartType) -> None:
    """Add a part type (a parts file's) to CATALOG, its class to CLASS_NAMES; the same definition again is
    a no-op, another under a name taken is refused."""
    if pt.name in CATALOG:
        if CATALOG[pt.name] != pt:
            raise ConfigError(f"part type {pt.name!r} is defined already (a built-in type or another parts file); "
                              "give it another name")
        return
    register_class(pt.class_name)
    CATALOG[pt.name] = pt


def part_type(name: str) -> PartType:
    """Look a part type up by name; the error names the valid choices."""
    try:
        return CATALOG[name]
    except KeyError:
        raise ConfigError(f"unknown part type {name!r}; valid: {', '.join(sorted(CATALOG))}") from None

