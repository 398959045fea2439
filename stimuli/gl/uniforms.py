"""The kernel's uniforms, declared once: this table writes the shader's declarations, and the
renderer may set only names it holds.

Each entry has the GLSL type (written with the kernel's precision macros REAL, VEC2, VEC3 and
MAT3, so one declaration serves float32 and float64), whether it is an array over the scene's
surfaces, and the preprocessor condition under which the kernel uses it. A name the renderer
sets that is not here is an error; a name here that the compiler removed from a specialised
program (its feature is off, or this variant does not read it) is skipped.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The condition under which some surface is textured.
_TEXTURED = "TEX_CHECKER || TEX_DOTS || TEX_RANDOM_DOTS"

#: The line of stimuli/shaders/quadric.frag that the declarations replace.
MARKER = "// @uniforms (declared in stimuli/gl/uniforms.py)"


@dataclass(frozen=True)
class Uniform:
    """One uniform of the kernel."""

    name: str
    glsl_type: str
    per_surface: bool = False
    when: str = ""  # preprocessor condition; empty: always declared
    note: str = ""
    qualifiers: str = ""  # written before `uniform` (an image's format and access)

    def declaration(self) -> str:
        size = "[NSURF]" if self.per_surface else ""
        lead = f"{self.qualifiers} " if self.qualifiers else ""
        text = f"{lead}uniform {self.glsl_type} {self.name}{size};"
        return f"{text}  // {self.note}" if self.note else text


UNIFORMS: tuple[Uniform, ...] = (
    Uniform("u_screen", "vec2", note="W, H (SCALED: the target's, in its pixels)"),
    Uniform("u_scale", "float", when="SCALED", note="target pixels per design pixel"),
    Uniform("u_origin", "vec2", when="PLACED", note="the image's pixel (0, 0) on the target"),
    Uniform("u_interleave", "ivec2", when="PLACED", note="0 all, 1 rows, 2 columns; parity"),
    Uniform("u_camera", "VEC3", note="optical axis image point cx, cy, and z_p"),
    Uniform("u_bounds", "vec4", True, note="pixel rectangle i_lo, i_hi, j_lo, j_hi it can cover"),
    Uniform("u_to_local", "MAT3", True, note="eye frame -> local frame"),
    Uniform("u_to_eye", "MAT3", True, note="local frame -> eye frame"),
    Uniform("u_A", "MAT3", True, note="local quadratic form, scaled to order 1"),
    Uniform("u_h1", "VEC3", True, note="half the gradient at x1, exact and rounded once"),
    Uniform("u_f1", "REAL", True, note="the value at x1, exact and rounded once"),
    Uniform("u_t0", "REAL", True, note="ray parameter of x1's depth"),
    Uniform("u_p0", "VEC2", True, note="the pixel-grid point nearest x1's image"),
    Uniform("u_e", "VEC3", True, note="the eye in the local frame, relative to x1"),
    Uniform("u_u1", "VEC3", True, note="x1 in the local frame"),
    Uniform("u_tb_A", "MAT3", True, "TEXTBOOK", "the eye-frame Q, scaled by a power of two"),
    Uniform("u_tb_b", "VEC3", True, "TEXTBOOK"),
    Uniform("u_tb_c", "REAL", True, "TEXTBOOK"),
    Uniform(
        "u_tb_local", "MAT3", True, "TEXTBOOK", "eye frame -> local (u, v, w) about the centre"
    ),
    Uniform("u_tb_local_offset", "VEC3", True, "TEXTBOOK"),
    Uniform("u_tb_clip", "MAT3", True, "TEXTBOOK", "eye frame -> clip coordinates"),
    Uniform("u_tb_clip_offset", "VEC3", True, "TEXTBOOK"),
    Uniform("u_clip_matrix", "MAT3", True, "CLIP"),
    Uniform("u_clip_offset", "VEC3", True, "CLIP"),
    Uniform("u_clip_lo", "VEC3", True, "CLIP", "-1e300 (fp64) or -3e38 (fp32) where not clipped"),
    Uniform("u_clip_hi", "VEC3", True, "CLIP"),
    Uniform("u_light", "VEC3", note="unit vector towards a distant light"),
    Uniform("u_light_local", "VEC3", True, note="the same in each surface's local frame"),
    Uniform("u_x1", "VEC3", True, "SHADOWS", "x1 in the eye frame"),
    Uniform("u_light_pos", "VEC3", when="POINT_LIGHT", note="the point light, eye frame"),
    Uniform("u_light_pos_local", "VEC3", True, "POINT_LIGHT", "the point light, local, about x1"),
    Uniform("u_falloff", "REAL", when="POINT_LIGHT", note="reference distance^2; 0: none"),
    Uniform("u_ambient", "REAL"),
    Uniform("u_intensity", "REAL"),
    Uniform("u_background", "float"),
    Uniform("u_albedo", "REAL", True),
    Uniform("u_specular", "REAL", True, "SPECULAR"),
    Uniform("u_shininess", "float", True, "SPECULAR"),
    Uniform("u_tex_kind", "int", True, _TEXTURED, "0 none, 1 checker, 2 dots, 3 random dots"),
    Uniform("u_tex_size", "REAL", True, _TEXTURED),
    Uniform("u_tex_contrast", "REAL", True, _TEXTURED),
    Uniform("u_dot_radius", "REAL", True, _TEXTURED),
    Uniform("u_tex_seed", "uint", True, "TEX_RANDOM_DOTS"),
    Uniform("u_tex_aging", "int", True, "TEX_DOT_LIFETIME", "1: its dots have a lifetime"),
    Uniform("u_tex_ticks", "uint", True, "TEX_DOT_LIFETIME", "the clock, 1/65536 lifetimes"),
    Uniform(
        "u_lut",
        "sampler2D",
        when="!OUTPUT_GBUFFER",
        note="code values at L^(1/4): texel i, entries i and i + 1",
    ),
    Uniform("u_lut_size", "int", when="!OUTPUT_GBUFFER"),
    Uniform("u_base", "ivec2", when="COMPUTE", note="the dispatch's first pixel (GL rows up)"),
    Uniform(
        "u_target",
        "image2D",
        when="COMPUTE",
        note="the image unit of the display image's pixels",
        qualifiers="layout(TARGET_FORMAT) writeonly",
    ),
)

BY_NAME = {u.name: u for u in UNIFORMS}


def declarations() -> list[str]:
    """Return the GLSL declarations of every uniform, each group under its condition."""
    lines: list[str] = []
    current = ""
    for u in UNIFORMS:
        if u.when != current:
            if current:
                lines.append("#endif")
            if u.when:
                lines.append(f"#if {u.when}")
            current = u.when
        lines.append(u.declaration())
    if current:
        lines.append("#endif")
    return lines


def with_declarations(source: str) -> str:
    """Return the kernel's source with the marker line replaced by the declarations.

    A `#line` directive after them keeps the compiler's line numbers those of the file.
    """
    lines = source.splitlines()
    at = lines.index(MARKER)
    return "\n".join([*lines[:at], *declarations(), f"#line {at + 2}", *lines[at + 1 :]]) + "\n"
