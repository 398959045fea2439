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
    """Return the unit vector towards the light (axis convention: slant 0 is from the eye)."""
    return normal_from_slant_tilt_axis(light.slant_deg, light.tilt_deg)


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
    raise ValueError(f"unknown texture kind {texture.kind!r}")


def shade(
    normal: FloatArray,
    view: FloatArray,
    local: FloatArray,
    light: Light,
    material: Material,
    texture: Texture,
) -> FloatArray:
    """Return the relative luminance in [0, 1] at hits with unit normals and view vectors.

    `view` points from the surface towards the eye (any length); `local` is the hit in the
    surface's local frame, for the texture.
    """
    dtype = normal.dtype
    ld = light_direction(light).astype(dtype)
    # fmax: where no normal exists (a cone's apex, NaN) only the ambient term remains
    n_dot_l = np.fmax(normal[..., 0] * ld[0] + normal[..., 1] * ld[1] + normal[..., 2] * ld[2], 0.0)
    albedo = texture_albedo(texture, material.albedo, local)
    lum = albedo * (light.ambient + light.intensity * n_dot_l)
    if material.specular > 0.0:
        v = view / np.linalg.norm(view, axis=-1, keepdims=True)
        half = v + ld
        half /= np.linalg.norm(half, axis=-1, keepdims=True)
        n_dot_h = np.fmax(np.sum(normal * half, axis=-1), 0.0)
        lum = lum + material.specular * light.intensity * n_dot_h**material.shininess * (
            n_dot_l > 0
        )
    out: FloatArray = np.clip(lum, 0.0, 1.0).astype(dtype)
    return out
