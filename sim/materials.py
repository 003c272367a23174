"""Materials of the parts: density and look (colour, specular highlight, shininess).

Densities in kg/m^3 from handbook values; the look is what the renderer uses, so that
steel shines and plastic does not.
"""

from __future__ import annotations

from dataclasses import dataclass

from binpick.sim.errors import ConfigError


@dataclass(frozen=True, kw_only=True)
class Material:
    """density: kg/m^3.  rgba: nominal colour.  specular, shininess, reflectance: MuJoCo material
    terms in [0, 1].  colour_jitter: largest change per channel when colours are randomized."""

    name: str
    density: float
    rgba: tuple[float, float, float, float]
    specular: float
    shininess: float
    reflectance: float = 0.0
    colour_jitter: float = 0.06

    def __post_init__(self) -> None:
        if self.density <= 0:
            raise ConfigError(f"material {self.name!r}: density must be positive, got {self.density}")
        if not all(0.0 <= x <= 1.0 for x in (*self.rgba, self.specular, self.shininess, self.reflectance)):
            raise ConfigError(f"material {self.name!r}: colour and surface terms must lie in [0, 1]")


MATERIALS: dict[str, Material] = {m.name: m for m in (
    Material(name="bright_steel", density=7850.0, rgba=(0.74, 0.75, 0.78, 1.0), specular=0.9, shininess=0.85,
             reflectance=0.15),
    Material(name="black_oxide_steel", density=7850.0, rgba=(0.16, 0.16, 0.18, 1.0), specular=0.6, shininess=0.6),
    Material(name="chrome_vanadium", density=7850.0, rgba=(0.66, 0.68, 0.70, 1.0), specular=0.8, shininess=0.7,
             reflectance=0.1),
    Material(name="spring_steel", density=7850.0, rgba=(0.28, 0.27, 0.26, 1.0), specular=0.5, shininess=0.5),
    Material(name="brass", density=8500.0, rgba=(0.80, 0.64, 0.28, 1.0), specular=0.8, shininess=0.75,
             reflectance=0.1),
    Material(name="tinned_copper", density=8900.0, rgba=(0.78, 0.55, 0.40, 1.0), specular=0.7, shininess=0.6),
    Material(name="red_pvc", density=1400.0, rgba=(0.78, 0.12, 0.10, 1.0), specular=0.2, shininess=0.3),
    Material(name="black_plastic", density=1140.0, rgba=(0.08, 0.08, 0.09, 1.0), specular=0.2, shininess=0.2),
    Material(name="white_plastic", density=1140.0, rgba=(0.88, 0.86, 0.80, 1.0), specular=0.2, shininess=0.2),
    Material(name="paper", density=700.0, rgba=(0.92, 0.92, 0.95, 1.0), specular=0.05, shininess=0.1),
    Material(name="wood", density=600.0, rgba=(0.72, 0.55, 0.35, 1.0), specular=0.05, shininess=0.1),
    Material(name="aluminium", density=2700.0, rgba=(0.75, 0.10, 0.12, 1.0), specular=0.8, shininess=0.8,
             reflectance=0.1),
    Material(name="mesh_fabric", density=300.0, rgba=(0.70, 0.72, 0.76, 1.0), specular=0.05, shininess=0.1,
             colour_jitter=0.25),
    Material(name="coloured_plastic", density=1200.0, rgba=(0.25, 0.45, 0.80, 1.0), specular=0.3, shininess=0.4),
)}


def material(name: str) -> Material:
    """Look a material up by name; the error names the valid choices."""
    try:
        return MATERIALS[name]
    except KeyError:
        raise ConfigError(f"unknown material {name!r}; valid: {', '.join(MATERIALS)}") from None
