"""Meshes made in tests (no files shipped): a hex nut built with trimesh, written as STL."""

from __future__ import annotations

import numpy as np
import trimesh


def hex_nut(across_flats_mm: float = 13.0, bore_mm: float = 8.0, thickness_mm: float = 6.5) -> trimesh.Trimesh:
    """A hex nut (mm) with a hexagonal bore: two concentric hexagons at two heights, watertight."""
    a = np.arange(6) * np.pi / 3 + np.pi / 6

    def hexagon(across_flats: float) -> np.ndarray:
        r = across_flats / np.sqrt(3.0)
        return np.c_[r * np.cos(a), r * np.sin(a)]

    outer, inner = hexagon(across_flats_mm), hexagon(bore_mm)
    verts = np.vstack([np.c_[p, np.full(6, z)] for z in (0.0, thickness_mm) for p in (outer, inner)])
    o0, i0, o1, i1 = (np.arange(6) + 6 * k for k in range(4))
    faces = []
    for k in range(6):
        n = (k + 1) % 6
        faces += [[o0[k], o0[n], i0[n]], [o0[k], i0[n], i0[k]],  # bottom face
                  [o1[k], i1[n], o1[n]], [o1[k], i1[k], i1[n]],  # top face
                  [o0[k], o1[n], o0[n]], [o0[k], o1[k], o1[n]],  # flats
                  [i0[k], i0[n], i1[n]], [i0[k], i1[n], i1[k]]]  # bore
    mesh = trimesh.Trimesh(verts, faces, process=True)
    trimesh.repair.fix_normals(mesh)
    return mesh


def write_parts_file(folder, mesh: trimesh.Trimesh, name: str, units: str = "mm", extra: str = "") -> str:
    """folder/NAME.stl and folder/parts.toml declaring it (class hex_nut); returns the parts file's path."""
    mesh.export(str(folder / f"{name}.stl"))
    path = folder / "parts.toml"
    path.write_text(f'[[part]]\nname = "{name}"\nclass = "hex_nut"\nmesh = "{name}.stl"\nunits = "{units}"\n'
                    f'material = "bright_steel"\n{extra}')
    return str(path)
