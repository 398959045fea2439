"""A scene as plain data: surfaces with their materials and textures, and the light.

The engine never sees the YAML models; `quadprobe.config` converts them to these types.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from quadprobe.stimuli.camera import Camera, Projection
from quadprobe.stimuli.geometry import Quadric
from quadprobe.stimuli.motion import Motion, moved

TextureKind = Literal["none", "checker", "dots", "random_dots"]
#: When a random-dot texture draws a new pattern: never (fixed), every trial, every frame.
Resample = Literal["never", "trial", "frame"]
RESAMPLE: tuple[str, ...] = Resample.__args__  # type: ignore[attr-defined]


@dataclass(frozen=True)
class Light:
    """A distant light, its direction (towards the light) by slant/tilt in the axis convention,
    or a point light at `position_px` (eye frame), optionally with inverse-square falloff.

    Luminance = albedo * (ambient + intensity * direct * max(0, n . l)) + specular term (Todd &
    Mingolla 1983 use Lambertian shading with an ambient term), where direct is 0 at a point in
    cast shadow (`cast_shadows`: the ray from it towards the light meets a surface first), else
    1, times (falloff_reference_px / r)^2 at distance r from a point light with falloff.
    """

    slant_deg: float = 30.0
    tilt_deg: float = 135.0
    ambient: float = 0.1
    intensity: float = 0.9
    cast_shadows: bool = False
    #: a point light's place in the eye frame (px); None: a distant light (slant, tilt)
    position_px: tuple[float, float, float] | None = None
    #: inverse-square falloff: the distance (px) at which a point light gives `intensity`
    falloff_reference_px: float | None = None

    @property
    def is_point(self) -> bool:
        """Whether this is a point light."""
        return self.position_px is not None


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
    dots uniform by surface area in expectation. `resample` (random dots only) asks a session
    for a new pattern every trial or every frame (`dot_seeds`).
    """

    kind: TextureKind = "none"
    size_px: float = 20.0
    contrast: float = 0.5
    dot_radius_px: float = 5.0
    seed: int = 0
    resample: Resample = "never"
    #: random dots that live this long (s), each reborn elsewhere in its cell at a time of its
    #: own (`quadprobe.stimuli.shading.random_dot_offsets`); None: dots live for ever
    lifetime_s: float | None = None
    #: the time at which a textured surface is drawn (s from the motion's start): the age of
    #: dots with a lifetime (`Scene.at` sets it)
    clock_s: float = 0.0

    def dot_ticks(self) -> int | None:
        """Return the clock in 1/65536ths of a dot's lifetime, as a 32-bit word (None: dots
        without a lifetime). A dot's generation is its cell's phase plus this, over 65536."""
        if self.lifetime_s is None:
            return None
        return math.floor(self.clock_s / self.lifetime_s * 65536.0) % 2**32


@dataclass(frozen=True)
class SceneSurface:
    """One surface of a scene; `motion` turns it over time (`quadprobe.stimuli.motion`), its
    quadric being the reference pose (angle 0)."""

    quadric: Quadric
    material: Material = field(default_factory=Material)
    texture: Texture = field(default_factory=Texture)
    motion: Motion | None = None

    def at(self, t: float) -> SceneSurface:
        """Return the surface in its pose at time t, without motion (static), its dots aged to
        t where they have a lifetime."""
        out = self
        if self.texture.lifetime_s is not None:
            out = replace(out, texture=replace(self.texture, clock_s=float(t)))
        if self.motion is None:
            return out
        q = moved(self.quadric, self.motion.rotation(t), np.array(self.motion.about))
        return replace(out, quadric=q, motion=None)


@dataclass(frozen=True)
class Scene:
    """Surfaces (drawn nearest-first per pixel), the light, the supersampling factor, and the
    projection it is seen in (`quadprobe.stimuli.camera`; `camera_of` gives its camera)."""

    id: str
    surfaces: tuple[SceneSurface, ...]
    light: Light = field(default_factory=Light)
    antialias: int = 1
    background_luminance: float = 0.05
    projection: Projection = "perspective"

    def camera_of(self, display: Camera) -> Camera:
        """Return the camera this scene is seen through on a display: the display's own, with
        the scene's projection."""
        return display.with_projection(self.projection)

    @property
    def moving(self) -> bool:
        """Whether any surface moves."""
        return any(s.motion is not None for s in self.surfaces)

    @property
    def animated(self) -> bool:
        """Whether the scene changes over time: a surface moves, or has dots with a lifetime."""
        return self.moving or any(s.texture.lifetime_s is not None for s in self.surfaces)

    def at(self, t: float) -> Scene:
        """Return the scene at time t (seconds from the motion's start): every surface in its
        pose, its dots aged; static."""
        if not self.animated:
            return self
        return replace(self, surfaces=tuple(s.at(t) for s in self.surfaces))


def resampled_seed(seed: int, session_seed: int, trial_index: int, frame: int | None = None) -> int:
    """Return the pattern seed of a resampled random-dot texture for a trial (and a frame).

    The rule, reproducible in any language: the decimal numbers `seed/session_seed/trial_index/
    frame` (an absent frame written `-`) as ASCII, hashed with BLAKE2b to an 8-byte digest; the
    seed is its first 4 bytes read little-endian. The session seed is in the session's sidecar.
    """
    parts = (seed, session_seed, trial_index, frame)
    text = "/".join("-" if p is None else str(int(p)) for p in parts)
    digest = hashlib.blake2b(text.encode("ascii"), digest_size=8).digest()
    return int.from_bytes(digest[:4], "little")


def resample_kind(scene: Scene) -> Resample:
    """Return how often a scene's look changes: "frame" if any surface resamples per frame,
    else "trial" if any does per trial, else "never"."""
    kinds = {s.texture.resample for s in scene.surfaces if s.texture.kind == "random_dots"}
    return "frame" if "frame" in kinds else "trial" if "trial" in kinds else "never"


def dot_seeds(
    scene: Scene, session_seed: int, trial_index: int, frame: int
) -> tuple[int, ...] | None:
    """Return each surface's texture seed at a trial's frame (frame counted from the trial's
    first stimulus frame), or None when the scene never resamples: a surface resampled per
    trial gets `resampled_seed(seed, session_seed, trial_index)`, one resampled per frame
    `resampled_seed(seed, session_seed, trial_index, frame)`, any other keeps its seed."""
    if resample_kind(scene) == "never":
        return None
    out = []
    for s in scene.surfaces:
        t = s.texture
        if t.kind != "random_dots" or t.resample == "never":
            out.append(t.seed)
        elif t.resample == "trial":
            out.append(resampled_seed(t.seed, session_seed, trial_index))
        else:
            out.append(resampled_seed(t.seed, session_seed, trial_index, frame))
    return tuple(out)


def with_dot_seeds(scene: Scene, seeds: tuple[int, ...]) -> Scene:
    """Return the scene with these texture seeds, one per surface (`dot_seeds`)."""
    if len(seeds) != len(scene.surfaces):
        raise ValueError(f"{len(seeds)} seeds for a scene of {len(scene.surfaces)} surfaces")
    surfaces = tuple(
        s if s.texture.seed == k else replace(s, texture=replace(s.texture, seed=k))
        for s, k in zip(scene.surfaces, seeds, strict=True)
    )
    return replace(scene, surfaces=surfaces)
