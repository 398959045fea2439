"""The kernel in WebGL2's dialect (GLSL ES 3.00): the same quadric.frag, specialised the same
way, behind an ES header.

`web_fragment_source` gives a scene's fragment shader for a browser: the fp32 path (WebGL2
has no doubles), no compute shader, with `precision highp` for floats, integers and the integer
sampler, and the uniform declarations of `stimuli/gl/uniforms.py`. `web_uniforms` gives the
values the page sets, computed here by the engine (`GLRenderer.uniform_values`), each with the
GLSL type and array length the page needs to set it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, replace
from typing import Any

from quadprobe.stimuli.camera import Camera
from quadprobe.stimuli.gl.program import DEFINES, Features, scene_features, shader_source
from quadprobe.stimuli.gl.uniforms import BY_NAME, with_declarations
from quadprobe.stimuli.scene import Scene

#: The header of every WebGL2 kernel: ES 3.00 has no default float precision in fragment
#: shaders; highp (IEEE float32 where the browser offers it: the page checks) throughout.
ES_HEADER = (
    "#version 300 es\n"
    "precision highp float;\n"
    "precision highp int;\n"
    "precision highp usampler2D;\n"
    "precision highp sampler2D;\n"
    # ES 3.00 has no `precise` (the desktop kernel's guard against fused multiply-adds in its
    # error-free steps); without it a browser may fuse them, which the page's check of sampled
    # pixels against the engine's values bounds
    "#define precise\n"
)

#: What the kernel's GLSL 4.50 has that ES 3.00 spells differently.
_ES_TYPES = {"REAL": "float", "VEC2": "vec2", "VEC3": "vec3", "MAT3": "mat3"}


def web_features(scene: Scene, *, gbuffer: bool, scaled: bool = True) -> Features:
    """A scene's features for the browser: fp32, drawn by the fragment shader, at the scale
    the participant's measured screen and distance give (`SCALED`; False: the design's size)."""
    features = scene_features(scene, fp64=False, gbuffer=gbuffer)
    return replace(features, COMPUTE=0, FP64=False, SCALED=scaled)


def web_fragment_source(features: Features) -> str:
    """The kernel's fragment shader in GLSL ES 3.00 for a feature set (fp32, no compute)."""
    if features.FP64 or features.COMPUTE:
        raise ValueError("WebGL2 draws the fp32 kernel with the fragment shader")
    defines = asdict(features)
    unknown = sorted(set(defines) - set(DEFINES))
    if unknown:
        raise ValueError(f"unknown shader define(s) {', '.join(unknown)}")
    lines = [ES_HEADER.rstrip("\n")]
    lines += [f"#define {k} {int(v)}" for k, v in defines.items()]
    lines.append("#line 1")
    return "\n".join(lines) + "\n" + with_declarations(shader_source("quadric.frag"))


def web_vertex_source() -> str:
    """The full-screen triangle, in ES 3.00."""
    return "#version 300 es\n" + shader_source("fullscreen.vert")


def web_uniforms(scene: Scene, camera: Camera) -> list[dict[str, Any]]:
    """The uniforms a page sets for the scene (fp32): name, GLSL type (ES spelling), array
    length (1 for a single value) and the flat float or integer values."""
    from quadprobe.stimuli.gl.renderer import uniform_values

    values = uniform_values(scene, camera)
    out = []
    for name, flat in values.items():
        u = BY_NAME[name]
        glsl = _ES_TYPES.get(u.glsl_type, u.glsl_type)
        count = len(scene.surfaces) if u.per_surface else 1
        out.append({"name": name, "type": glsl, "count": count, "array": u.per_surface,
                    "values": [v.item() for v in flat]})  # fmt: skip
    return out


#: Tolerances of the page's check, the issue's targets: relative depth and normal angle.
DEPTH_TOLERANCE = 1e-5
NORMAL_TOLERANCE_DEG = 0.05
#: Hits steeper than this (view slant) are not sampled: float32's normal error grows towards
#: grazing rays, as the desktop kernel's error model says (stimuli/gl/precision.py).
SAMPLE_MAX_SLANT_DEG = 80.0


def reference_samples(scene: Scene, camera: Camera, count: int = 2000, seed: int = 0,
                      scale: float = 1.0) -> list[list[float]]:  # fmt: skip
    """Pixels of the scene's screen rectangle with the engine's float64 values, for a page to
    compare its G-buffer with: [x, y, surface, t, nx, ny, nz] (surface -1: a miss, its other
    values 0). A pixel is taken only where its centre and its four corners see the same surface
    (or none), so that no sample lies on a silhouette where float32 and float64 may disagree,
    and a hit only up to `SAMPLE_MAX_SLANT_DEG` from the line of sight. With `scale` the pixels
    are a target's drawn `scale` times the design's size: pixel (x, y) shows the design's image
    point ((x + 1/2) / scale, (y + 1/2) / scale)."""
    import numpy as np

    from quadprobe.stimuli.orientation import slant_tilt_view
    from quadprobe.stimuli.tracer import SceneTracer, union_bounds

    tracer = SceneTracer(scene, camera)
    bounds = union_bounds([p.bounds for p in tracer.prepared])
    i_lo, j_lo = (math.floor(bounds[k] * scale) for k in (0, 2))
    i_hi, j_hi = (math.ceil(bounds[k] * scale) for k in (1, 3))
    rng = np.random.default_rng([seed, 0x3E6])
    n = 4 * count
    x = rng.integers(i_lo, max(i_lo + 1, i_hi), n)
    y = rng.integers(j_lo, max(j_lo + 1, j_hi), n)
    centre = tracer.trace((x + 0.5) / scale, (y + 0.5) / scale, shading=False)
    same = np.ones(n, dtype=bool)
    for dx, dy in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)):
        corner = tracer.trace((x + dx) / scale, (y + dy) / scale, shading=False)
        same &= corner.surface == centre.surface
    normal = np.stack(centre.normal, axis=-1).astype(np.float64)
    direction = np.stack(centre.direction, axis=-1).astype(np.float64)
    hit = centre.surface >= 0
    slant = np.full(n, 0.0)
    slant[hit] = slant_tilt_view(normal[hit], direction[hit])[0]
    keep = np.flatnonzero(same & (~hit | (slant <= SAMPLE_MAX_SLANT_DEG)))[:count]
    out: list[list[float]] = []
    for k in keep:
        if hit[k]:
            out.append([int(x[k]), int(y[k]), int(centre.surface[k]), float(centre.t[k]),
                        *(float(v) for v in normal[k])])  # fmt: skip
        else:
            out.append([int(x[k]), int(y[k]), -1, 0.0, 0.0, 0.0, 0.0])
    return out


def web_drawable(scene: Scene, camera: Camera) -> str | None:
    """None if a browser can draw the scene as the lab does, else why not: WebGL2 has float32
    alone, and a scene for which `auto` would choose float64 (its predicted float32 normal
    error, over every pose of a moving scene, at or above 0.01 degrees) is refused."""
    from quadprobe.stimuli.gl.precision import AUTO_FP32_BELOW_DEG, choose_precision_moving

    precision, bound = choose_precision_moving(scene, camera)
    if precision == "fp32":
        return None
    return (
        f"float32 would draw it with a normal error of up to {bound:.3g} degrees (predicted; "
        f"the lab draws it in float64 above {AUTO_FP32_BELOW_DEG:g}), and a browser has float32 "
        "alone"
    )
