"""Parts files (`--parts FILE`, or `part_files` of a scene): a user's part types in TOML, mesh parts and
parameterised standard parts side by side, registered in the catalog so scenes use them by name
(`--set part_types=hex_nut_M8,washer_M12`).

    [[part]]
    name = "hex_nut_M8"        # the part type's name (unique)
    class = "hex_nut"          # its detection class (a new class is appended to CLASS_NAMES)
    mesh = "hex_nut_M8.stl"    # STL / OBJ / PLY / GLB, relative to this file
    units = "mm"               # the mesh's length unit: m, cm, mm (default), in
    material = "bright_steel"  # sim/materials.py: look and density
    # density = 7850           # kg/m^3, instead of the material's
    # grasp_point_mm = [0, 0, 3], grasp_width_mm = 13, jaw = "across" | "along" | "free": else from the
    # principal axes (sim/mesh_parts.py);  pick = false: a sorting cell skips it

    [[part]]
    name = "washer_M12"
    standard = "ISO 7089"      # a parameterised standard part: ISO 4762 (d_mm, dk_mm, k_mm, length_mm),
    d1_mm = 13.0               # ISO 7089 (d1_mm, d2_mm, h_mm), ISO 2338 (d_mm, length_mm)
    d2_mm = 24.0
    h_mm = 2.5

Every error names the file, the part and the key."""

from __future__ import annotations

import hashlib
import inspect
from pathlib import Path

from binpick.sim.catalog import STANDARD_PARTS, register_part_type
from binpick.sim.classes import register_class
from binpick.sim.errors import ConfigError
from binpick.sim.files import parse_toml, read_input
from binpick.sim.materials import material
from binpick.sim.mesh_parts import MeshPartSpec, mesh_part
from binpick.sim.parts import PartType

MESH_KEYS = ("name", "class", "mesh", "units", "material", "density", "grasp_point_mm", "grasp_width_mm", "jaw",
             "pick")
_LOADED: dict[tuple[str, str], tuple[PartType, ...]] = {}  # (path, digest) -> its part types
_PARSED: dict[tuple, tuple[bytes, list[dict]]] = {}  # the file's stat -> (its bytes, its [[part]] tables)
_DIGESTS: dict[tuple, str] = {}  # the stats of the file and its meshes -> digest


def digest(path: Path) -> str:
    """sha256 of a parts file and of every mesh it names (what a recorded run config holds of it); computed
    again only where a file changed (a config is recorded once per datagen frame)."""
    path = Path(path)
    raw, entries = _parsed(path)
    meshes = [path.parent / e["mesh"] for e in entries if isinstance(e.get("mesh"), str)]
    key = (_stat(path), *(_stat(m) if m.is_file() else None for m in meshes))
    if key not in _DIGESTS:
        h = hashlib.sha256(raw)
        for mesh in meshes:
            if mesh.is_file():
                h.update(mesh.read_bytes())
        _DIGESTS[key] = h.hexdigest()[:16]
    return _DIGESTS[key]


def load_part_file(path: Path) -> tuple[PartType, ...]:
    """Read a parts file and register its part types (once per file content in a process)."""
    path = Path(path).resolve()
    key = (str(path), digest(path))
    if key not in _LOADED:
        types = tuple(_part(path, k, entry) for k, entry in enumerate(_parsed(path)[1]))
        for pt in types:
            register_part_type(pt)
        _LOADED[key] = types
    return _LOADED[key]


def _stat(path: Path) -> tuple:
    try:
        st = path.stat()
    except OSError as e:
        raise ConfigError(f"parts file {path}: cannot be read ({e.strerror or e})") from None
    return str(path), st.st_mtime_ns, st.st_size


def _parsed(path: Path) -> tuple[bytes, list[dict]]:
    """The file's bytes and its [[part]] tables, read and checked once per version of the file."""
    key = _stat(path)
    if key not in _PARSED:
        raw = read_input(path, f"parts file {path}")
        data = parse_toml(raw, f"parts file {path}")
        unknown = sorted(set(data) - {"part"})
        if unknown:
            raise ConfigError(f"parts file {path}: unknown key {unknown[0]!r}; valid: part (as [[part]] tables)")
        parts = data.get("part", [])
        if not isinstance(parts, list) or not parts or not all(isinstance(p, dict) for p in parts):
            raise ConfigError(f"parts file {path}: declare each part in a [[part]] table (none found)")
        _PARSED[key] = (raw, parts)
    return _PARSED[key]


def _part(path: Path, index: int, entry: dict) -> PartType:
    name = entry.get("name")
    where = f"parts file {path}: part {name or index + 1!r}"
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where}: needs a name")
    if ("mesh" in entry) == ("standard" in entry):
        raise ConfigError(f"{where}: give either mesh = FILE or standard = one of {', '.join(STANDARD_PARTS)}")
    try:
        if "mesh" in entry:
            return _mesh_part(path, where, entry)
        return _standard_part(where, entry)
    except ConfigError as e:
        raise ConfigError(str(e) if str(e).startswith("parts file") else f"{where}: {e}") from None


def _mesh_part(path: Path, where: str, entry: dict) -> PartType:
    unknown = sorted(set(entry) - set(MESH_KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r}; valid: {', '.join(MESH_KEYS)}")
    mm = {k: entry[k] for k in ("grasp_point_mm", "grasp_width_mm") if k in entry}
    for k, v in mm.items():
        values = v if isinstance(v, list) else [v]
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in values) or \
                (k == "grasp_point_mm" and len(values) != 3):
            raise ConfigError(f"{where}: {k} = {v!r} is not {'three numbers' if k == 'grasp_point_mm' else 'a number'}")
    class_name = entry.get("class", entry["name"])
    register_class(class_name)
    look = material(entry.get("material", "bright_steel"))
    spec = MeshPartSpec(name=entry["name"], class_name=class_name, path=path.parent / str(entry["mesh"]),
                        units=entry.get("units", "mm"), material=look.name, density=entry.get("density"),
                        grasp_point=tuple(x / 1000 for x in mm["grasp_point_mm"]) if "grasp_point_mm" in mm else None,
                        grasp_width=mm["grasp_width_mm"] / 1000 if "grasp_width_mm" in mm else None,
                        jaw=entry.get("jaw"), pick=bool(entry.get("pick", True)))
    return mesh_part(spec, look.density)


def _standard_part(where: str, entry: dict) -> PartType:
    build = STANDARD_PARTS.get(entry["standard"])
    if build is None:
        raise ConfigError(f"{where}: standard {entry['standard']!r} is unknown; valid: {', '.join(STANDARD_PARTS)}")
    parameters = {p: param for p, param in inspect.signature(build).parameters.items() if p != "name"}
    params = list(parameters)
    options = {k: v for k, v in entry.items() if k not in ("name", "standard", "class")}
    unknown = sorted(set(options) - set(params))
    missing = [p for p, param in parameters.items() if param.default is inspect.Parameter.empty and p not in options]
    if unknown or missing:
        raise ConfigError(f"{where}: {'unknown key ' + repr(unknown[0]) if unknown else 'missing ' + missing[0]}; "
                          f"{entry['standard']} takes {', '.join(params)}, class")
    for k, v in options.items():
        if k.endswith("_mm") and (isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= 150):
            raise ConfigError(f"{where}: {k} = {v!r} is not a size in mm (0-150)")
    if "class" in entry:
        register_class(entry["class"])
        options["class_name"] = entry["class"]
    return build(entry["name"], **options)
