"""The output formatter checked on a GL context: every level, even and odd offsets, the special
values and the T-Lock line, against the NumPy reference (`quadprobe.stimuli.output`).

`check_output` is what `quadprobe check-output` runs on the lab display's own GL (the window's
context) or headless, and what `quadprobe bench --study output` reports for EGL and OSMesa:
a driver or a GPU that rounds, dithers or offsets the frame shows here as mismatches.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import moderngl
import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.gl.output import (
    OutputFormatter,
    drive_texture,
    output_framebuffer,
    read_rgb,
)
from quadprobe.stimuli.output import TLOCK_PIXELS, OutputFormat, check_tlock_row

#: All 65,536 levels of 16 bits, as float32 drive values k / 65535, in a 256 x 256 ramp.
RAMP = (np.arange(65536, dtype=np.float64) / 65535.0).astype(np.float32).reshape(256, 256)

#: Inputs the formatter must clamp: NaN (both signs), -0, negative, 1 and over, infinities, the
#: smallest subnormal, 2^-17 (below which every level rounds to 0) and the float just under 1.
SPECIAL = np.array(
    [np.nan, -np.nan, -0.0, -1e-30, -1.0, -np.inf, 1.0, 1.0000001, 7.0, np.inf, 0.0, 1e-45,
     2.0**-17, 1.0 - 2.0**-24],
    dtype=np.float32,
)  # fmt: skip

#: Window offsets of the drawn image: even and odd in x and y.
OFFSETS = ((0, 0), (1, 0), (0, 1), (1, 1))


def format_image(ctx: moderngl.Context, fmt: OutputFormat, img: NDArray[np.float32],
                 dx: int = 0, dy: int = 0,
                 clut: NDArray[np.integer] | None = None) -> NDArray[np.int64]:  # fmt: skip
    """Format a drive image (rows top first) into a window 2 px larger each way, its texel
    (0, 0) at window pixel (dx, dy) from the bottom left; return the window's (R, G, B), rows
    top first, read back."""
    h, w = img.shape
    with ctx:
        fbo = output_framebuffer(ctx, fmt, (w + 2, h + 2))
        formatter = OutputFormatter(ctx, fmt)
        if clut is not None:
            formatter.set_clut(clut)
        data = np.zeros((h, w, 4), dtype=np.float32)
        data[..., 0] = img[::-1]
        tex = drive_texture(ctx, (w, h), data.tobytes())
        try:
            formatter.draw(tex, fbo, origin=(dx, dy))
            return read_rgb(fbo, fmt)
        finally:
            if ctx.screen is not None:  # a window's: bound, not the framebuffer released here
                ctx.screen.use()
            tex.release()
            fbo.color_attachments[0].release()
            fbo.release()
            formatter.vao.release()
            formatter.prog.release()
            if formatter.clut is not None:
                formatter.clut.release()


def image_part(got: NDArray[np.int64], h: int, w: int, dx: int, dy: int) -> NDArray[np.int64]:
    """The drawn image's pixels out of `format_image`'s window."""
    top = got.shape[0] - dy - h
    return got[top : top + h, dx : dx + w]


@dataclass
class OutputCheck:
    """What `check_output` found: mismatching pixels per part (0 everywhere: exact)."""

    mode: str
    pixels: dict[str, int] = field(default_factory=dict)
    mismatches: dict[str, int] = field(default_factory=dict)
    #: the ramp's formatted bytes at offset (0, 0), for counting levels through a DAC
    ramp_rgb: NDArray[np.int64] | None = None

    @property
    def exact(self) -> bool:
        return not any(self.mismatches.values())


def ramp_image(fmt: OutputFormat) -> NDArray[np.float32]:
    """The 65,536-level ramp as the output draws it: color++/c48 pairs hold one level."""
    return np.repeat(RAMP, 2, axis=1) if fmt.kind == 4 else RAMP


def check_output(ctx: moderngl.Context, fmt: OutputFormat) -> OutputCheck:
    """Draw the ramp at each offset (bits++: the T-Lock line of 256 CLUTs that together send
    all 65,536 values, and its indices), then the special values, and compare each with the
    reference encoder."""
    result = OutputCheck(fmt.mode)
    if fmt.kind == 5:
        img = np.tile(RAMP.ravel(), 3)[: 64 * TLOCK_PIXELS].reshape(64, TLOCK_PIXELS)
        bad_rows = 0
        for r in range(256):
            clut = np.arange(256) * 256 + r
            got = format_image(ctx, fmt, img, 0, 0, clut)
            bad_rows += bool(check_tlock_row(got[0], clut))
            if r == 0:
                part = image_part(got, *img.shape, 0, 0)[1:]
                want = fmt.encode(img, clut=clut)[1:]
                result.mismatches["indices"] = int(np.any(part != want, axis=-1).sum())
                result.pixels["indices"] = part.shape[0] * part.shape[1]
        result.mismatches["T-Lock lines"] = bad_rows
        result.pixels["T-Lock lines"] = 256
    else:
        img = ramp_image(fmt)
        for dx, dy in OFFSETS:
            got = image_part(format_image(ctx, fmt, img, dx, dy), *img.shape, dx, dy)
            name = f"ramp at ({dx}, {dy})"
            result.mismatches[name] = int(np.any(got != fmt.encode(img, x0=dx), axis=-1).sum())
            result.pixels[name] = img.size
            if (dx, dy) == (0, 0):
                result.ramp_rgb = got
    special = np.tile(np.repeat(SPECIAL, 2), (4, 40))[:, :TLOCK_PIXELS]
    identity = np.arange(256) * 257 if fmt.kind == 5 else None
    h, w = special.shape
    got = image_part(format_image(ctx, fmt, special, 0, 0, identity), h, w, 0, 0)
    start = 1 if fmt.kind == 5 else 0
    want = fmt.encode(special, clut=identity)
    result.mismatches["NaN, negative, over range"] = int(
        np.any(got[start:] != want[start:], axis=-1).sum()
    )
    result.pixels["NaN, negative, over range"] = got[start:].shape[0] * got.shape[1]
    return result
