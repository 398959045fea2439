"""Shader specialisation: each scene's program holds only the code that scene uses.

A program is the kernel (`stimuli/shaders/quadric.frag`) behind a header of `#define`s
generated from a `Features` set; programs are compiled once per context and feature set.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from functools import cache
from importlib import resources

import moderngl
import numpy as np

from quadprobe.stimuli.gl.uniforms import with_declarations
from quadprobe.stimuli.scene import Scene

GLSL_VERSION = "#version 450 core"

#: Every define the kernel understands; any other name is an error.
DEFINES = (
    "NSURF",
    "FP64",
    "ROTATED",
    "FULL_A",
    "CLIP",
    "TEX_CHECKER",
    "TEX_DOTS",
    "TEX_RANDOM_DOTS",
    "TEX_DOT_LIFETIME",
    "SPECULAR",
    "AA",
    "OUTPUT_GBUFFER",
    "DITHER",
    "DRIVE",
    "SHADOWS",
    "POINT_LIGHT",
    "ORTHO",
    "PLACED",
    "TEXTBOOK",
    "SCALED",
    "COMPUTE",
)


@dataclass(frozen=True)
class Features:
    """What a scene's program needs; each field becomes one `#define`."""

    NSURF: int
    FP64: bool = False
    ROTATED: bool = False
    FULL_A: bool = False
    CLIP: bool = False
    TEX_CHECKER: bool = False
    TEX_DOTS: bool = False
    TEX_RANDOM_DOTS: bool = False
    TEX_DOT_LIFETIME: bool = False
    SPECULAR: bool = False
    AA: int = 1
    OUTPUT_GBUFFER: bool = False
    DITHER: bool = False
    #: the display image in drive values, for an output formatter (`stimuli.output`)
    DRIVE: bool = False
    SHADOWS: bool = False
    POINT_LIGHT: bool = False
    ORTHO: bool = False
    PLACED: bool = False
    TEXTBOOK: bool = False
    #: the image drawn `u_scale` times its size (a browser's measured screen: webgl.py)
    SCALED: bool = False
    #: 0: a fragment shader; n > 0: the display image by a compute shader, n pixels of a row
    #: per invocation (`stimuli.gl.renderer.DISPLAY_PIXELS`)
    COMPUTE: int = 0


def scene_features(
    scene: Scene, *, fp64: bool, gbuffer: bool, dither: bool = False, drive: bool = False
) -> Features:
    """Return the features a scene uses: surface count, rotation terms, clipping, textures,
    its projection..."""
    rotated = any(
        not np.array_equal(s.quadric.rotation, np.eye(3))
        or np.any(s.quadric.A - np.diag(np.diag(s.quadric.A)))
        for s in scene.surfaces
    )
    # the named types keep A diagonal in their local frame; a general quadric's reduction
    # leaves off-diagonal terms of rounding size, which the kernel must then use
    full_a = any(np.any(s.quadric.A - np.diag(np.diag(s.quadric.A))) for s in scene.surfaces)
    kinds = {s.texture.kind for s in scene.surfaces}
    return Features(
        NSURF=len(scene.surfaces),
        FP64=fp64,
        ROTATED=bool(rotated),
        FULL_A=bool(full_a),
        CLIP=any(s.quadric.clip is not None for s in scene.surfaces),
        TEX_CHECKER="checker" in kinds,
        TEX_DOTS="dots" in kinds,
        TEX_RANDOM_DOTS="random_dots" in kinds,
        TEX_DOT_LIFETIME=any(
            s.texture.kind == "random_dots" and s.texture.lifetime_s is not None
            for s in scene.surfaces
        ),
        SPECULAR=any(s.material.specular > 0 for s in scene.surfaces),
        AA=scene.antialias,
        OUTPUT_GBUFFER=gbuffer,
        DITHER=dither and not gbuffer and not drive,
        DRIVE=drive and not gbuffer,
        SHADOWS=scene.light.cast_shadows,
        POINT_LIGHT=scene.light.is_point,
        ORTHO=scene.projection == "orthographic",
    )


@cache
def shader_source(name: str) -> str:
    """Return a file of stimuli/shaders/, read once."""
    return resources.files("quadprobe.stimuli.shaders").joinpath(name).read_text(encoding="utf-8")


def versioned(name: str) -> str:
    """Return a shader file of stimuli/shaders/ behind the `#version` line."""
    return GLSL_VERSION + "\n" + shader_source(name)


def specialise(source: str, defines: Mapping[str, int | bool]) -> str:
    """Return the shader source behind a `#version` line and the given `#define`s.

    Raises
    ------
    ValueError
        For a define the kernel does not know (a typo would otherwise compile silently).
    """
    unknown = sorted(set(defines) - set(DEFINES))
    if unknown:
        raise ValueError(
            f"unknown shader define(s) {', '.join(unknown)}; known: {', '.join(DEFINES)}"
        )
    lines = [GLSL_VERSION]
    if defines.get("FP64"):
        lines.append("#extension GL_ARB_gpu_shader_fp64 : require")
    lines += [f"#define {k} {int(v)}" for k, v in defines.items()]
    lines.append("#line 1")
    return "\n".join(lines) + "\n" + source


def fragment_source(features: Features, kernel: str | None = None) -> str:
    """Return the specialised fragment shader of a feature set (of `kernel`, a variant of
    quadric.frag's text, when given)."""
    source = shader_source("quadric.frag") if kernel is None else kernel
    return specialise(with_declarations(source), asdict(features))


class ProgramCache:
    """Compiled programs of one context, by feature set.

    `kernel` replaces quadric.frag's text: the bench's measurements of what a step of the kernel
    costs draw with variants that leave it out (`quadprobe.benchmarks.kernel`); nothing else
    does.
    """

    def __init__(self, ctx: moderngl.Context, kernel: str | None = None) -> None:
        self.ctx = ctx
        self.kernel = kernel
        self._programs: dict[Features, moderngl.Program | moderngl.ComputeShader] = {}

    def get(self, features: Features) -> moderngl.Program | moderngl.ComputeShader:
        """Return the program of a feature set, compiling it the first time: a compute shader
        where `features.COMPUTE`, else the full-screen triangle and the fragment shader."""
        prog = self._programs.get(features)
        if prog is None:
            source = fragment_source(features, self.kernel)
            if features.COMPUTE:
                prog = self.ctx.compute_shader(source)
            else:
                prog = self.ctx.program(vertex_shader=versioned("fullscreen.vert"),
                                        fragment_shader=source)  # fmt: skip
            self._programs[features] = prog
        return prog

    def __len__(self) -> int:
        return len(self._programs)
