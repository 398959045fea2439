"""Luminance of a surface point: Lambertian with ambient, Blinn-Phong highlight, solid texture.

Shading follows Todd & Mingolla (1983): relative luminance from the unit normal and a distant
light; texture follows Todd & Mingolla (1984): a pattern fixed in the surface's own frame, so it
deforms with the surface's projection. Everything here is linear relative luminance in [0, 1];
encoding for the display is `quadprobe.stimuli.colour`'s job. The GLSL kernel mirrors these
functions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.orientation import normal_from_slant_tilt_axis
from quadprobe.stimuli.scene import Light, Material, Texture

FloatArray = NDArray[np.float64]


def light_direction(light: Light) -> FloatArray:
    """Return the unit vector towards a distant light (axis convention: slant 0 is from the
    eye); for a point light, zeros (its direction depends on the point: `light_towards`)."""
    if light.is_point:
        return np.zeros(3)
    return normal_from_slant_tilt_axis(light.slant_deg, light.tilt_deg)


def light_towards(
    light: Light, points: NDArray[np.floating]
) -> tuple[NDArray[np.floating], NDArray[np.floating]]:
    """Return, at eye-frame points (..., 3), the vector l towards the light (..., 3) that a
    shadow ray follows, and the falloff of its direct light (...).

    A distant light: l its unit direction, falloff 1. A point light P: l = P - x, unnormalised
    (the ray x + u l reaches the light at u = 1), falloff (reference / |l|)^2 with inverse-square
    falloff, else 1.
    """
    pts = np.asarray(points)
    if light.position_px is None:
        ld = light_direction(light).astype(pts.dtype)
        return np.broadcast_to(ld, pts.shape), np.ones(pts.shape[:-1], dtype=pts.dtype)
    lv = np.asarray(light.position_px, dtype=pts.dtype) - pts
    if light.falloff_reference_px is None:
        return lv, np.ones(pts.shape[:-1], dtype=pts.dtype)
    ref = np.asarray(light.falloff_reference_px, dtype=pts.dtype)
    return lv, (ref * ref) / np.sum(lv * lv, axis=-1)


#: The random-dot texture's cells repeat after this many along each axis (2^24: float32 holds
#: every integer up to it, so both kernels hash the same cell).
DOT_CELL_PERIOD = 16777216.0


def pcg3d(x: NDArray[np.uint32], y: NDArray[np.uint32], z: NDArray[np.uint32]) -> tuple[
    NDArray[np.uint32], NDArray[np.uint32], NDArray[np.uint32]
]:  # fmt: skip
    """Return the PCG3D hash of 32-bit words (Jarzynski & Olano 2020), wrapping as GLSL's uint."""
    a, c = np.uint32(1664525), np.uint32(1013904223)
    x, y, z = x * a + c, y * a + c, z * a + c
    x = x + y * z
    y = y + z * x
    z = z + x * y
    x, y, z = x ^ (x >> np.uint32(16)), y ^ (y >> np.uint32(16)), z ^ (z >> np.uint32(16))
    x = x + y * z
    y = y + z * x
    z = z + x * y
    return x, y, z


#: Multipliers that mix a dot's generation into its seed and its cell into its phase
#: (odd 32-bit constants: 2^32 / golden ratio, and PCG's own multiplier).
GENERATION_MIX = 2654435769
PHASE_MIX = 2891336453


def random_dot_offsets(cells: FloatArray, seed: int, ticks: int | None = None) -> FloatArray:
    """Return where in each cell (..., 3 integer-valued indices) its dot's centre lies, in
    [0, 1)^3: the top 24 bits of the PCG3D hash of the index (taken modulo `DOT_CELL_PERIOD`)
    mixed with the seed. Exact in float32 and float64 alike, so both kernels agree.

    With `ticks` (dots with a lifetime: the clock in 1/65536ths of a lifetime, `Texture.
    dot_ticks`) each cell has a phase, the top 16 bits of the hash x of (index.x ^ p, index.y,
    index.z ^ p), p = seed * PHASE_MIX; its dot's generation is (ticks + phase) >> 16, in 32-bit
    words; and the seed of its place is seed ^ (generation * GENERATION_MIX). So each dot lives
    one lifetime, and the cells' rebirths are spread evenly over it."""
    wrapped = np.mod(cells, DOT_CELL_PERIOD).astype(np.uint32)
    s: NDArray[np.uint32] = np.full(wrapped.shape[:-1], seed, dtype=np.uint32)
    with np.errstate(over="ignore"):
        if ticks is not None:
            p = s * np.uint32(PHASE_MIX)
            phase = pcg3d(wrapped[..., 0] ^ p, wrapped[..., 1], wrapped[..., 2] ^ p)[0]
            generation = (np.uint32(ticks) + (phase >> np.uint32(16))) >> np.uint32(16)
            s = s ^ (generation * np.uint32(GENERATION_MIX))
        h = pcg3d(
            wrapped[..., 0] ^ s, wrapped[..., 1] ^ (s * np.uint32(747796405)), wrapped[..., 2]
        )
    scale = np.asarray(2.0**-24, dtype=cells.dtype)
    return np.stack([(v >> np.uint32(8)).astype(cells.dtype) * scale for v in h], axis=-1)


def texture_albedo(texture: Texture, albedo: float, local: FloatArray) -> FloatArray:
    """Return the albedo at local-frame points (..., 3) under a solid texture."""
    if texture.kind == "none":
        return np.asarray(albedo, dtype=local.dtype)  # broadcasts: the same everywhere
    cell = local / texture.size_px
    if texture.kind == "checker":
        parity = np.sum(np.floor(cell), axis=-1) % 2.0
        checker: FloatArray = albedo * (1.0 - texture.contrast * parity)
        return checker
    if texture.kind == "dots":
        nearest = cell - np.round(cell)
        inside = np.sum(nearest * nearest, axis=-1) * texture.size_px**2 <= texture.dot_radius_px**2
        return albedo * np.where(inside, 1.0 - texture.contrast, 1.0)
    if texture.kind == "random_dots":
        # one dot per cell; with the radius at most half a cell only the 2 x 2 x 2 cells
        # around the nearest cell corner can hold a centre within reach
        base = np.floor(cell - np.asarray(0.5, dtype=cell.dtype))
        r2 = np.asarray(texture.dot_radius_px**2, dtype=cell.dtype)
        s2 = np.asarray(texture.size_px**2, dtype=cell.dtype)
        on = np.zeros(cell.shape[:-1], dtype=bool)
        for corner in np.ndindex(2, 2, 2):
            c = base + np.asarray(corner, dtype=cell.dtype)
            off = cell - (c + random_dot_offsets(c, texture.seed, texture.dot_ticks()))
            on |= np.sum(off * off, axis=-1) * s2 <= r2
        return albedo * np.where(on, 1.0 - texture.contrast, 1.0)
    raise ValueError(f"unknown texture kind {texture.kind!r}")


def shade(
    normal: FloatArray,
    view: FloatArray,
    local: FloatArray,
    light: Light,
    material: Material,
    texture: Texture,
    towards: NDArray[np.floating] | None = None,
    direct: NDArray[np.floating] | None = None,
) -> FloatArray:
    """Return the relative luminance in [0, 1] at hits with unit normals and view vectors.

    `view` points from the surface towards the eye (any length); `local` is the hit in the
    surface's local frame, for the texture. `towards` (..., 3) is the direction towards the
    light at each hit (`light_towards`: unit for a distant light, P - x for a point light; the
    default is the distant light's); `direct` (...) scales the direct light at each hit: 0 in
    cast shadow, the falloff of a point light (default 1).
    """
    dtype = normal.dtype
    if towards is None:
        ld = np.broadcast_to(light_direction(light).astype(dtype), normal.shape)
    else:
        ld = np.asarray(towards, dtype=dtype)
        if light.is_point:
            ld = ld / np.sqrt(np.sum(ld * ld, axis=-1, keepdims=True))
    # fmax: where no normal exists (a cone's apex, NaN) only the ambient term remains
    n_dot_l = np.fmax(
        normal[..., 0] * ld[..., 0] + normal[..., 1] * ld[..., 1] + normal[..., 2] * ld[..., 2],
        0.0,
    )
    albedo = texture_albedo(texture, material.albedo, local)
    strength = light.intensity if direct is None else light.intensity * direct
    lum = albedo * (light.ambient + strength * n_dot_l)
    if material.specular > 0.0:
        v = view / np.linalg.norm(view, axis=-1, keepdims=True)
        half = v + ld
        half /= np.linalg.norm(half, axis=-1, keepdims=True)
        n_dot_h = np.fmax(np.sum(normal * half, axis=-1), 0.0)
        lum = lum + material.specular * strength * n_dot_h**material.shininess * (n_dot_l > 0)
    out: FloatArray = np.clip(lum, 0.0, 1.0).astype(dtype)
    return out
