"""The output formatter on the GPU: a frame in drive values formatted for its output.

`OutputFormatter` compiles `stimuli/shaders/output_format.frag` for one `OutputFormat` and
draws a drive image (a float32 texture) onto a framebuffer of the output's depth; the NumPy
reference is `quadprobe.stimuli.output`. `drive_texture` and `output_framebuffer` make the
targets a formatted frame needs; `read_rgb` reads a framebuffer's bytes back, rows top first.
"""

from __future__ import annotations

import moderngl
import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.gl.program import GLSL_VERSION, shader_source, versioned
from quadprobe.stimuli.output import OutputError, OutputFormat

#: GL's RGB10_A2 internal format: 10 bits per colour channel.
GL_RGB10_A2 = 0x8059


def drive_texture(ctx: moderngl.Context, size: tuple[int, int],
                  data: bytes | None = None) -> moderngl.Texture:  # fmt: skip
    """A float32 RGBA texture of drive values (the formatter reads its red channel), sampled
    at its texels exactly (nearest, no mipmaps)."""
    tex = ctx.texture(size, 4, data, dtype="f4")
    tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    tex.repeat_x = tex.repeat_y = False
    return tex


def output_framebuffer(ctx: moderngl.Context, fmt: OutputFormat,
                       size: tuple[int, int]) -> moderngl.Framebuffer:  # fmt: skip
    """A framebuffer as the output's window has: 10 bits per channel for rgb10, else 8."""
    if fmt.framebuffer_bits == 10:
        tex = ctx.texture(size, 4, dtype="f4", internal_format=GL_RGB10_A2)
    else:
        tex = ctx.texture(size, 4)
    return ctx.framebuffer(color_attachments=[tex])


def read_rgb(fbo: moderngl.Framebuffer, fmt: OutputFormat,
             viewport: tuple[int, int, int, int] | None = None) -> NDArray[np.int64]:  # fmt: skip
    """The framebuffer's (R, G, B) as whole numbers (0..1023 for rgb10), rows top first. A
    window's own framebuffer is first copied to one of its kind (GL reads the default
    framebuffer only through its named buffers, which moderngl's read does not use)."""
    if fbo.glo == 0:
        ctx = fbo.ctx
        copy = output_framebuffer(ctx, fmt, fbo.size)
        try:
            ctx.copy_framebuffer(copy, fbo)
            return read_rgb(copy, fmt, viewport)
        finally:
            fbo.use()  # the window's framebuffer bound again, not the copy released here
            copy.color_attachments[0].release()
            copy.release()
    vp = viewport if viewport is not None else (0, 0, *fbo.size)
    w, h = vp[2], vp[3]
    if fmt.framebuffer_bits == 10:
        raw = np.frombuffer(fbo.read(viewport=vp, components=3, dtype="f4"), dtype=np.float32)
        rgb = np.rint(raw.astype(np.float64) * 1023.0).astype(np.int64)
    else:
        raw8 = np.frombuffer(fbo.read(viewport=vp, components=3), dtype=np.uint8)
        rgb = raw8.astype(np.int64)
    return np.ascontiguousarray(rgb.reshape(h, w, 3)[::-1])


class OutputFormatter:
    """The formatting pass of one output, compiled once on a context."""

    def __init__(self, ctx: moderngl.Context, fmt: OutputFormat) -> None:
        if not fmt.formatted:
            raise OutputError("rgb8 is written by the kernel itself: it has no formatting pass")
        self.ctx = ctx
        self.fmt = fmt
        defines = (
            f"#define OUTPUT_KIND {fmt.kind}\n#define LEVELS {fmt.levels}\n"
            f"#define COLUMNS_AVERAGE {int(fmt.columns == 'average')}\n#line 1\n"
        )
        self.prog = ctx.program(
            vertex_shader=versioned("fullscreen.vert"),
            fragment_shader=f"{GLSL_VERSION}\n{defines}{shader_source('output_format.frag')}",
        )
        self.vao = ctx.vertex_array(self.prog, [])
        self._set("u_drive", 0)
        self._set("u_screen_x0", fmt.screen_x0)
        self._set("u_blue_to_red", fmt.blue_to_red)
        self.clut: moderngl.Texture | None = None
        self._clut_values: NDArray[np.int64] | None = None

    def _set(self, name: str, value: object) -> None:
        if name in self.prog:  # a uniform the compiled mode does not use is not there
            self.prog[name].value = value  # type: ignore[union-attr]

    def set_clut(self, clut: NDArray[np.integer]) -> None:
        """bits++: the CLUT (256 whole 16-bit entries, grey or per channel) each frame sends."""
        c = np.asarray(clut)
        if c.ndim == 1:
            c = np.repeat(c[:, None], 3, axis=1)
        if c.shape != (256, 3) or c.min() < 0 or c.max() > 65535:
            raise OutputError("a Bits++ CLUT is 256 entries (per channel) from 0 to 65535")
        self._clut_values = c.astype(np.int64)
        data = np.zeros((256, 4), dtype=np.float32)
        data[:, :3] = c  # whole numbers below 2^24: exact in float32
        if self.clut is None:
            self.clut = self.ctx.texture((256, 1), 4, data.tobytes(), dtype="f4")
            self.clut.filter = (moderngl.NEAREST, moderngl.NEAREST)
        else:
            self.clut.write(data.tobytes())

    def draw(self, drive: moderngl.Texture, target: moderngl.Framebuffer,
             origin: tuple[int, int] = (0, 0),
             viewport: tuple[int, int, int, int] | None = None) -> None:  # fmt: skip
        """Format `drive` onto `target`: its texel (0, 0) is the window's pixel `origin` (GL:
        rows up); `viewport` (default: all of target) limits what is drawn. With bits++ the
        target's top row is the T-Lock line."""
        if self.fmt.kind == 5:
            if self.clut is None:
                raise OutputError("bits++: set the CLUT before the first frame")
            self.clut.use(location=1)
            self._set("u_clut", 1)
            self._set("u_tlock_row", target.size[1] - 1)
        drive.use(location=0)
        self._set("u_drive_origin", tuple(origin))
        target.use()
        vp = viewport if viewport is not None else (0, 0, *target.size)
        target.viewport = vp
        target.scissor = vp
        self.vao.render(moderngl.TRIANGLES, vertices=3)
        target.scissor = (0, 0, *target.size)
        target.viewport = (0, 0, *target.size)
