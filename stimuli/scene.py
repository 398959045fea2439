"""A scene as plain data: surfaces with their materials and textures, and the light.

The engine never sees the YAML models; `quadprobe.config` converts them to these types.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from quadprobe.stimuli.geometry import Quadric

TextureKind = Literal["none", "checker", "dots", "random_dots"]


@dataclass(frozen=True)
class Light:
    """A distant light; its direction (towards the light) by slant/tilt in the axis convention.

    Luminance = albedo * (ambient + intensity * max(0, n . l)) + specular term (Todd & Mingolla
    1983 use Lambertian shading with an ambient term).
    """

    slant_deg: float = 30.0
    tilt_deg: float = 135.0
    ambient: float = 0.1
    intensity: float = 0.9


@dataclass(frozen=True)
class Material:
    """Lambertian albedo and an optional Blinn-Phong highlight."""

    albedo: float = 0.8
    specular: float = 0.0
    shininess: float = 20.0


@dataclass(frozen=True)
class Texture:
    """A solid texture fixed to the surface's local frame (Todd & Mingolla 1984).

    ``checker``: cubes of side `size_px` alternate between full albedo and albedo * (1 -
    contrast). ``dots``: spheres of radius `dot_radius_px` on a cubic lattice of spacing
    `size_px` darken the albedo by `contrast`. ``random_dots``: one such sphere in each cube of
    side `size_px`, centred at a position hashed from the cube's index and `seed` (at most half
    a cube in radius): a random-dot pattern fixed on the surface, the same for both eyes, its
    dots uniform by surface area in expectation.
    """

    kind: TextureKind = "none"
    size_px: float = 20.0
    contrast: float = 0.5
    dot_radius_px: float = 5.0
    seed: int = 0


@dataclass(frozen=True)
class SceneSurface:
    """One surface of a scene."""

    quadric: Quadric
    material: Material = field(default_factory=Material)
    texture: Texture = field(default_factory=Texture)


@dataclass(frozen=True)
class Scene:
    """Surfaces (drawn nearest-first per pixel), the light, and the supersampling factor."""

    id: str
    surfaces: tuple[SceneSurface, ...]
    light: Light = field(default_factory=Light)
    antialias: int = 1
    background_luminance: float = 0.05
