"""What a session frame draws over the stimulus: the probe dot, the gauge figure, text screens.

Shapes are drawn in image pixels with anti-aliased edges (coverage from the distance to the
shape, one pixel wide) in one small program; their grey levels are the display's code values
for their luminance, from the same LUT as the stimulus. Text screens are rendered once with
Pillow into a texture.
"""

from __future__ import annotations

from collections.abc import Sequence

import moderngl
import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont

from quadprobe.session.gauge import Marks
from quadprobe.stimuli.colour import DisplayEncoding
from quadprobe.stimuli.gl.program import versioned

#: A text page's block of lines keeps inside this share of the view's width and height.
TEXT_FILL = 0.9
#: Line spacing of a text page (px) and its smallest letters (px).
TEXT_SPACING = 10
MIN_TEXT_PX = 8


def _wrapped(text: str, font: ImageFont.FreeTypeFont | ImageFont.ImageFont, width: float) -> str:
    """Return `text` with each of its lines broken between words to fit `width` px."""
    measure = ImageDraw.Draw(Image.new("L", (1, 1)))
    out = []
    for paragraph in text.split("\n"):
        line = ""
        for word in paragraph.split(" "):
            candidate = f"{line} {word}" if line else word
            if line and measure.textlength(candidate, font=font) > width:
                out.append(line)
                line = word
            else:
                line = candidate
        out.append(line)
    return "\n".join(out)


def fit_text(
    text: str, size: tuple[int, int]
) -> tuple[ImageFont.FreeTypeFont | ImageFont.ImageFont, str]:
    """Return the font and the line breaks of a text page in a view of `size` px: letters a
    fortieth of the height (16 px at least), the lines broken between words to fit, and the
    letters made smaller only where the block still does not fit (a side-by-side eye's half
    width, a small window)."""
    w, h = size
    measure = ImageDraw.Draw(Image.new("L", (1, 1)))
    px = max(16, h // 40)
    while True:
        font = ImageFont.load_default(size=px)
        lines = _wrapped(text, font, TEXT_FILL * w)
        box = measure.multiline_textbbox((0, 0), lines, font=font, spacing=TEXT_SPACING)
        fits = box[0] >= 0 and box[2] <= TEXT_FILL * w and box[3] <= TEXT_FILL * h
        if fits or px <= MIN_TEXT_PX:
            return font, lines
        px -= 1


def text_page(text: str, size: tuple[int, int], background: int, foreground: int) -> Image.Image:
    """Return a text page as an 8-bit image of `size` px: the block of lines centred."""
    w, h = size
    font, lines = fit_text(text, size)
    img = Image.new("L", (w, h), background)
    draw = ImageDraw.Draw(img)
    box = draw.multiline_textbbox((0, 0), lines, font=font, spacing=TEXT_SPACING)
    draw.multiline_text(((w - box[2]) / 2, (h - box[3]) / 2), lines, fill=foreground,
                        font=font, spacing=TEXT_SPACING)  # fmt: skip
    return img


class Overlay:
    """Draws probe dots, gauge figures and text screens on a moderngl framebuffer."""

    #: the rectangle (x0, y0, x1, y1, image pixels, y down) holding every pixel drawn since it
    #: was last set to None (None: nothing drawn); a stereo compositor recomposes only it
    touched: tuple[float, float, float, float] | None = None
    #: where the marks' image sits on the target: its pixel (0, 0) (GL rows from the bottom),
    #: and 1 (2) with a parity: only its rows (columns) of that parity are drawn (a stereo
    #: eye's marks drawn straight on the display frame)
    origin: tuple[float, float] = (0.0, 0.0)
    interleave: tuple[int, int] = (0, 0)

    def __init__(
        self, ctx: moderngl.Context, encoding: DisplayEncoding, size: tuple[int, int]
    ) -> None:
        self.ctx = ctx
        self.encoding = encoding
        self.size = size
        self.prog = ctx.program(
            vertex_shader=versioned("overlay_marks.vert"),
            fragment_shader=versioned("overlay_marks.frag"),
        )
        self.prog["u_size"].value = (float(size[0]), float(size[1]))  # type: ignore[union-attr]
        self.tex_prog = ctx.program(
            vertex_shader=versioned("overlay_image.vert"),
            fragment_shader=versioned("overlay_image.frag"),
        )
        quad = np.array([0, 0, 1, 0, 0, 1, 1, 1], dtype="f4")
        self.quad_vbo = ctx.buffer(quad.tobytes())
        self.quad_vao = ctx.vertex_array(self.tex_prog, [(self.quad_vbo, "2f", "in_pos")])
        self._texts: dict[str, moderngl.Texture] = {}
        self._codes: dict[float, float] = {}
        self.label_prog = ctx.program(
            vertex_shader=versioned("overlay_label.vert"),
            fragment_shader=versioned("overlay_image.frag"),
        )
        self.label_prog["u_size"].value = (float(size[0]), float(size[1]))  # type: ignore[union-attr]
        self.label_vao = ctx.vertex_array(self.label_prog, [(self.quad_vbo, "2f", "in_pos")])
        self._labels: dict[tuple[str, float, float], moderngl.Texture] = {}

    def _touch(self, x0: float, y0: float, x1: float, y1: float) -> None:
        t = self.touched
        self.touched = (x0, y0, x1, y1) if t is None else (
            min(t[0], x0), min(t[1], y0), max(t[2], x1), max(t[3], y1))  # fmt: skip

    def code(self, luminance: float) -> float:
        """Return the normalised code value of a relative luminance, through the display LUT
        (each luminance once: the marks ask for the same few at every frame); with a
        drive-value encoding, the drive value (an output formatter rounds it)."""
        code = self._codes.get(luminance)
        if code is None:
            code = float(self.encoding.shader_value(np.array([luminance]))[0])
            self._codes[luminance] = code
        return code

    def _shapes(self, shapes: NDArray[np.float64] | Sequence[Sequence[float]]) -> None:
        """Draw segments/discs: rows of (x0, y0, x1, y1, half width px, code value), each as
        two triangles over its box padded by the half width and a pixel (one array, no loop:
        the gauge's 130 shapes are drawn at every frame of a moving scene)."""
        s = np.asarray(shapes, dtype=np.float64).reshape(-1, 6)
        if not len(s):
            return
        pad = s[:, 4] + 1.0
        lo_x, hi_x = np.minimum(s[:, 0], s[:, 2]) - pad, np.maximum(s[:, 0], s[:, 2]) + pad
        lo_y, hi_y = np.minimum(s[:, 1], s[:, 3]) - pad, np.maximum(s[:, 1], s[:, 3]) + pad
        # every fragment lies in the triangles' boxes
        self._touch(float(lo_x.min()), float(lo_y.min()), float(hi_x.max()), float(hi_y.max()))
        verts = np.empty((len(s), 6, 8), dtype=np.float64)
        verts[..., 0] = np.stack([lo_x, hi_x, lo_x, hi_x, hi_x, lo_x], axis=1)
        verts[..., 1] = np.stack([lo_y, lo_y, hi_y, lo_y, hi_y, hi_y], axis=1)
        verts[..., 2:] = s[:, None, :]
        self.prog["u_origin"].value = self.origin  # type: ignore[union-attr]
        self.prog["u_interleave"].value = self.interleave  # type: ignore[union-attr]
        vbo = self.ctx.buffer(verts.astype("f4").tobytes())
        vao = self.ctx.vertex_array(
            self.prog, [(vbo, "2f 4f 2f", "in_pos", "in_shape", "in_style")]
        )
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        vao.render(moderngl.TRIANGLES)
        self.ctx.disable(moderngl.BLEND)
        vao.release()
        vbo.release()

    def flash(self, size: tuple[int, int]) -> None:
        """Draw the light-sensor patch: a disc of full luminance in the top-left corner, its
        radius a twentieth of the screen's height (at least 20 px)."""
        r = max(20.0, size[1] / 20.0)
        self._shapes([(r, r, r, r, r, self.code(1.0))])

    def probe(
        self, xy: tuple[float, float], radius_px: float, luminance: float,
        marks: Marks | None = None,
    ) -> None:  # fmt: skip
        """Draw the probe dot (on a ring of the outline's luminance)."""
        m = marks or Marks()
        shapes = []
        if m.probe_outline_px > 0:
            shapes.append((xy[0], xy[1], xy[0], xy[1], radius_px + m.probe_outline_px,
                           self.code(m.probe_outline_luminance)))  # fmt: skip
        shapes.append((xy[0], xy[1], xy[0], xy[1], radius_px, self.code(luminance)))
        self._shapes(shapes)

    def gauge(
        self, circle: NDArray[np.float64], stick: NDArray[np.float64], marks: Marks | None = None
    ) -> None:
        """Draw the gauge: its projected circle as segments, and the stick, each over its
        outline."""
        m = marks or Marks()
        pts = np.vstack([circle, circle[:1]]).astype(np.float64)
        # the circle's segments, then the stick: rows of (x0, y0, x1, y1)
        segments = np.vstack([np.hstack([pts[:-1], pts[1:]]),
                              np.asarray(stick, dtype=np.float64).reshape(1, 4)])  # fmt: skip
        hw = m.gauge_width_px / 2
        n = len(segments)
        parts = []
        if m.gauge_outline_px > 0:  # the outline first, all of it, so the lines stay on top
            c = self.code(m.gauge_outline_luminance)
            parts.append(np.column_stack([segments, np.full((n, 2), (hw + m.gauge_outline_px, c))]))
        c = self.code(m.gauge_luminance)
        parts.append(np.column_stack([segments, np.full((n, 2), (hw, c))]))
        self._shapes(np.vstack(parts))

    def text(self, text: str, background: float, foreground: float = 0.9) -> None:
        """Draw a whole-screen text page (rendered once per text)."""
        tex = self._texts.get(text)
        if tex is None:
            w, h = self.size
            if self.encoding.drive:
                tex = self._grey_texture(text_page(text, (w, h), 0, 255), background, foreground)
            else:
                bg, fg = round(self.code(background) * 255), round(self.code(foreground) * 255)
                img = text_page(text, (w, h), bg, fg)
                tex = self.ctx.texture((w, h), 1, img.tobytes())
            self._texts[text] = tex
        self._touch(0.0, 0.0, float(self.size[0]), float(self.size[1]))
        tex.use(location=0)
        self.tex_prog["u_image"].value = 0  # type: ignore[union-attr]
        self.quad_vao.render(moderngl.TRIANGLE_STRIP)

    def _grey_texture(self, mask: object, background: float, foreground: float
                      ) -> moderngl.Texture:  # fmt: skip
        """A float32 texture of drive values from a text mask (0: background, 255: the
        letters, between: their anti-aliased edges, mixed in drive values)."""
        m = np.asarray(mask, dtype=np.float32) / np.float32(255.0)
        bg, fg = np.float32(self.code(background)), np.float32(self.code(foreground))
        img = (bg + (fg - bg) * m).astype(np.float32)
        return self.ctx.texture((img.shape[1], img.shape[0]), 1, img.tobytes(), dtype="f4")

    def label_size_px(self) -> int:
        """Return the height of a label's letters (px): a fortieth of the screen, at least 14."""
        return max(14, self.size[1] // 40)

    def _label_texture(self, text: str, foreground: float, background: float) -> moderngl.Texture:
        key = (text, foreground, background)
        tex = self._labels.get(key)
        if tex is None:
            font = ImageFont.load_default(size=self.label_size_px())
            probe = ImageDraw.Draw(Image.new("L", (1, 1)))
            box = probe.textbbox((0, 0), text, font=font)
            pad = max(3, self.label_size_px() // 4)
            w, h = int(box[2] - box[0]) + 2 * pad, int(box[3] - box[1]) + 2 * pad
            drive = self.encoding.drive
            img = Image.new("L", (w, h), 0 if drive else round(self.code(background) * 255))
            fill = 255 if drive else round(self.code(foreground) * 255)
            ImageDraw.Draw(img).text((pad - box[0], pad - box[1]), text, font=font, fill=fill)
            if drive:
                tex = self._grey_texture(np.asarray(img), background, foreground)
            else:
                tex = self.ctx.texture((w, h), 1, img.tobytes())
            self._labels[key] = tex
        return tex

    def label(
        self, text: str, xy: tuple[float, float], foreground: float, background: float,
        *, beside_px: float | None = None,
    ) -> None:  # fmt: skip
        """Draw a text label on an opaque box (so it reads on any surface): with `beside_px`,
        to the upper right of a mark of that radius at xy; otherwise centred at the bottom of
        the screen with its centre at x = xy[0]."""
        tex = self._label_texture(text, foreground, background)
        w, h = tex.size
        if beside_px is not None:
            left, top = xy[0] + beside_px + 2.0, xy[1] - beside_px - 2.0 - h
            left = min(max(left, 0.0), self.size[0] - w)  # kept on the screen
            top = min(max(top, 0.0), self.size[1] - h)
        else:
            left, top = xy[0] - w / 2.0, self.size[1] - h - max(8.0, self.size[1] / 40.0)
        self._touch(float(round(left)), float(round(top)), float(round(left)) + w,
                    float(round(top)) + h)  # fmt: skip
        tex.use(location=0)
        self.label_prog["u_image"].value = 0  # type: ignore[union-attr]
        self.label_prog["u_rect"].value = (float(round(left)), float(round(top)), float(w),  # type: ignore[union-attr]
                                           float(h))  # fmt: skip
        self.label_vao.render(moderngl.TRIANGLE_STRIP)
