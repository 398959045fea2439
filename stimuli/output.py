"""Output encodings: how a drive value beyond 8 bits reaches the display's DAC.

The kernel's final step turns relative luminance into a *drive value* v in [0, 1] through the
display's calibration (`quadprobe.stimuli.colour.DisplayEncoding`). With the plain 8-bit
output it is rounded to a code value there; with any other output the frame is composed in
drive values (float32) and one formatting pass (`stimuli/shaders/output_format.frag`) rounds
each to the output's level q = round(v N) and packs q into the framebuffer's bytes as the
device reads them:

=============  ==========  ===========================================================
output         N           the pixel's bytes
=============  ==========  ===========================================================
rgb8           255         R = G = B = q (no formatting pass)
rgb10          1023        R = G = B = q in a 10-bit-per-channel framebuffer
pseudo_gray    1785        R = G = B = q div 7, plus one of 7 boosts of +1 on B, R, R+B,
                           G, G+B, R+G, in that order of luminance (bit-stealing)
mono++, m16    65535       R = q div 256, G = q mod 256, B = 0 (CRS Mono++, VPixx M16)
color++, c48   65535       a pair of columns is one pixel: the even column holds the high
                           bytes, the odd column the low bytes (CRS Color++, VPixx C48)
bits++         255         R = G = B = q, the index of a 256-entry, 16-bit CLUT sent in
                           the frame's top row (the T-Lock line: unlock code, 4 zero
                           pixels, each entry a high-byte and a low-byte pixel)
videoswitcher  255 (r + 1) B = min(255, q div r), R = q - r B, G = 0 (Li et al.'s attenuator,
                           r its blue-to-red ratio)
=============  ==========  ===========================================================

The rounding is half up, q = floor(v N + 1/2), after clamping: NaN and every negative value
(-0 included) give 0, 1 and above (+inf included) give N. The shader computes it in integers
from the float's bits, so it equals this module's float64 reference for every float32 v: v N
holds at most 40 significant bits, exact in float64, and the 1/2 added rounds it only where no
integer lies within (module tests).

This module is the NumPy reference of the formatter and of what each device makes of the
bytes (`device_levels`, for the emulated DAC), and the T-Lock line's encoder and check.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from quadprobe.stimuli.colour import DisplayEncoding

FloatArray = NDArray[np.float64]

OutputMode = Literal[
    "rgb8", "rgb10", "pseudo_gray", "mono++", "m16", "color++", "c48", "bits++", "videoswitcher"
]

#: Every output, in the order of the design document's table.
OUTPUT_MODES: tuple[OutputMode, ...] = (
    "rgb8", "rgb10", "pseudo_gray", "mono++", "m16", "color++", "c48", "bits++", "videoswitcher",
)  # fmt: skip

#: The kind of formatting each output needs (`OUTPUT_KIND` in output_format.frag).
KIND: dict[OutputMode, int] = {
    "rgb8": 0, "rgb10": 1, "pseudo_gray": 2, "mono++": 3, "m16": 3, "color++": 4, "c48": 4,
    "bits++": 5, "videoswitcher": 6,
}  # fmt: skip

#: The boosts of pseudo-gray's seven steps between two grey levels: +1 on (R, G, B), in the
#: order of the luminance they add (B < R < R+B < G < G+B < R+G under Rec. 709's and Rec.
#: 601's weights alike).
PSEUDO_GRAY_BOOSTS = ((0, 0, 0), (0, 0, 1), (1, 0, 0), (1, 0, 1), (0, 1, 0), (0, 1, 1), (1, 1, 0))

#: The T-Lock line's unlock code: 8 pixels, (R, G, B) each (CRS Bits++ manual).
TLOCK_UNLOCK = (
    (36, 106, 133), (63, 136, 163), (8, 19, 138), (211, 25, 46),
    (3, 115, 164), (112, 68, 9), (56, 41, 49), (34, 159, 208),
)  # fmt: skip
#: Pixels of the T-Lock line: the code, 4 zero pixels, 256 entries of two pixels each.
TLOCK_PIXELS = 8 + 4 + 2 * 256

#: The blue-to-red ratio the VideoSwitcher's documentation gives as typical; each box's own is
#: measured (`display.output.blue_to_red`).
TYPICAL_BLUE_TO_RED = 128


#: The DAC (bits) of each output's usual device: 8 per channel for pseudo-grey, 10 for a
#: 10-bit panel, 14 for CRS's Bits#/Display++ (Mono++, Color++, Bits++), 16 for VPixx's (M16,
#: C48) and for the VideoSwitcher's analogue mix (its resolution, counted at 16 bits).
TYPICAL_DAC_BITS: dict[OutputMode, int] = {
    "rgb8": 8, "pseudo_gray": 8, "rgb10": 10, "mono++": 14, "m16": 16, "color++": 14,
    "c48": 16, "bits++": 14, "videoswitcher": 16,
}  # fmt: skip


class OutputError(ValueError):
    """An output's settings or a frame's bytes cannot be used."""


@dataclass(frozen=True)
class OutputFormat:
    """One display output: its mode and the settings some modes take."""

    mode: OutputMode = "rgb8"
    #: color++/c48: which drive value a pair of columns shows: its even column's
    #: ("subsample") or the mean of its two ("average")
    columns: Literal["subsample", "average"] = "subsample"
    #: videoswitcher: the box's blue-to-red ratio (a whole number, 1 to 255)
    blue_to_red: int = TYPICAL_BLUE_TO_RED
    #: the window's left edge on the screen, in pixels (color++/c48 pair the screen's columns)
    screen_x0: int = 0

    def __post_init__(self) -> None:
        if self.mode not in KIND:
            raise OutputError(f"output {self.mode!r}: one of {', '.join(OUTPUT_MODES)}")
        if not 1 <= self.blue_to_red <= 255:
            raise OutputError(
                f"blue_to_red {self.blue_to_red}: the VideoSwitcher's ratio is 1 to 255"
            )

    @property
    def kind(self) -> int:
        return KIND[self.mode]

    @property
    def formatted(self) -> bool:
        """Whether frames are composed in drive values and formatted (all but rgb8)."""
        return self.mode != "rgb8"

    @property
    def levels(self) -> int:
        """N: the top level; the output shows N + 1 levels."""
        return top_level(self.mode, self.blue_to_red)

    @property
    def framebuffer_bits(self) -> int:
        return 10 if self.mode == "rgb10" else 8

    def encode(self, drive: NDArray[np.floating] | FloatArray, x0: int = 0,
               clut: NDArray[np.integer] | None = None) -> NDArray[np.int64]:  # fmt: skip
        """The reference formatter: the framebuffer's (R, G, B) of a drive image (rows top
        first, as the frame's own), drawn with its left column at window column `x0`.

        For color++/c48 each pair of screen columns (window column x is screen column
        `screen_x0 + x`; a pair starts at an even one) shows one drive value: its even
        column's ("subsample") or the mean of its two ("average", in float32 as the shader
        computes it). For bits++ the top row is the T-Lock line of `clut` (256 16-bit entries).
        """
        v = np.asarray(drive, dtype=np.float32)
        if v.ndim != 2:
            raise OutputError("the drive image must be 2-D (rows, columns)")
        h, w = v.shape
        out = np.zeros((h, w, 3), dtype=np.int64)
        if self.kind == 4:
            col = np.arange(w) + x0 + self.screen_x0
            even = col % 2 == 0
            first = np.where(even, np.arange(w), np.arange(w) - 1)
            # a pair cut by the image's edge takes the column the image holds
            a = v[:, np.clip(first, 0, w - 1)]
            b = v[:, np.clip(first + 1, 0, w - 1)]
            pair = a if self.columns == "subsample" else (a + b) * np.float32(0.5)
            q = quantize(pair, self.levels)
            byte = np.where(even[None, :], q >> 8, q & 255)
            out[:] = byte[..., None]
            return out
        q = quantize(v, self.levels)
        out[:] = pack_level(q, self.mode, self.blue_to_red)
        if self.kind == 5:
            if clut is None:
                raise OutputError("bits++ needs its CLUT (256 16-bit entries)")
            row = tlock_row(clut)
            n = min(w, TLOCK_PIXELS)
            out[0, :n] = row[:n]
            out[0, n:] = 0
        return out


def output_encoding(calibration: DisplayEncoding, fmt: OutputFormat) -> DisplayEncoding:
    """The encoding the kernel's final step uses for an output: the calibration itself, giving
    drive values, for every output beyond 8 bits but bits++, whose pixels are indices of a
    CLUT linear in luminance (index i shows i / 255 of the maximum: `bits_clut` holds the
    calibration, at 16 bits), so the kernel encodes luminance linearly."""
    if not fmt.formatted:
        return calibration
    if fmt.mode == "bits++":
        return DisplayEncoding("gamma", gamma=1.0, gain=calibration.gain, drive=True)
    return replace(calibration, drive=True)


def bits_clut(calibration: DisplayEncoding) -> NDArray[np.int64]:
    """The bits++ CLUT: entry i is the 16-bit drive value (float64, rounded half up) that
    shows relative luminance i / 255 through the calibration."""
    drive = calibration.encode(np.arange(256) / 255.0)
    return np.floor(np.clip(drive, 0.0, 1.0) * 65535.0 + 0.5).astype(np.int64)


def top_level(mode: OutputMode, blue_to_red: int = TYPICAL_BLUE_TO_RED) -> int:
    """N of an output (its levels are 0..N)."""
    if mode in ("rgb8", "bits++"):
        return 255
    if mode == "rgb10":
        return 1023
    if mode == "pseudo_gray":
        return 7 * 255
    if mode == "videoswitcher":
        return 255 * (blue_to_red + 1)
    return 65535


def quantize(drive: NDArray[np.floating] | FloatArray, n: int) -> NDArray[np.int64]:
    """q = floor(v n + 1/2) in float64 after clamping (NaN and negatives 0, 1 and above n)."""
    v = np.asarray(drive, dtype=np.float64)
    clean = np.where(np.isnan(v) | (v < 0.0), 0.0, np.minimum(v, 1.0))
    out: NDArray[np.int64] = np.floor(clean * n + 0.5).astype(np.int64)
    return out


def pack_level(q: NDArray[np.int64], mode: OutputMode, blue_to_red: int = TYPICAL_BLUE_TO_RED
               ) -> NDArray[np.int64]:  # fmt: skip
    """The (R, G, B) bytes of levels q (any shape; a last axis of 3 is added), for the outputs
    whose pixel holds its whole level (all but color++/c48)."""
    q = np.asarray(q, dtype=np.int64)
    rgb = np.zeros((*q.shape, 3), dtype=np.int64)
    kind = KIND[mode]
    if kind in (0, 1, 5):
        rgb[:] = q[..., None]
    elif kind == 2:
        base, step = np.divmod(q, 7)
        rgb[:] = base[..., None] + np.asarray(PSEUDO_GRAY_BOOSTS, dtype=np.int64)[step]
    elif kind == 3:
        rgb[..., 0], rgb[..., 1] = q >> 8, q & 255
    elif kind == 6:
        blue = np.minimum(255, q // blue_to_red)
        rgb[..., 0], rgb[..., 2] = q - blue_to_red * blue, blue
    else:
        raise OutputError(f"{mode}: a pair of columns holds one level (use OutputFormat.encode)")
    return rgb


def tlock_row(clut: NDArray[np.integer]) -> NDArray[np.int64]:
    """The T-Lock line (524 pixels of R, G, B) that loads a 256-entry CLUT of 16-bit values:
    shape (256,) for a grey CLUT or (256, 3) for one per channel."""
    c = np.asarray(clut)
    if c.shape == (256,):
        c = np.repeat(c[:, None], 3, axis=1)
    if c.shape != (256, 3) or not np.issubdtype(c.dtype, np.integer):
        raise OutputError(f"a Bits++ CLUT is 256 whole 16-bit entries (per channel), not {c.shape}")
    c = c.astype(np.int64)
    if c.min() < 0 or c.max() > 65535:
        raise OutputError("a Bits++ CLUT's entries are 0 to 65535")
    row = np.zeros((TLOCK_PIXELS, 3), dtype=np.int64)
    row[:8] = TLOCK_UNLOCK
    row[12::2] = c >> 8
    row[13::2] = c & 255
    return row


def check_tlock_row(row: NDArray[np.integer], clut: NDArray[np.integer]) -> list[str]:
    """What is wrong with a frame's top row as the device would read it: the unlock code or
    an entry of the CLUT it was meant to load not there to the bit (a spatial or temporal
    dither, a gamma table other than identity, scaling). An empty list: the row is exact."""
    got = np.asarray(row, dtype=np.int64)[:TLOCK_PIXELS]
    want = tlock_row(clut)
    if got.shape != want.shape:
        return [f"the top row has {got.shape[0]} pixels; the T-Lock line needs {TLOCK_PIXELS}"]
    problems: list[str] = []
    if not np.array_equal(got[:8], want[:8]):
        problems.append("the unlock code is not exact: the device ignores this CLUT")
    bad = np.flatnonzero(np.any(got[12:] != want[12:], axis=1))
    if bad.size:
        entries = np.unique(bad // 2)
        problems.append(
            f"{entries.size} CLUT entr{'y' if entries.size == 1 else 'ies'} differ from the "
            f"table sent (first: entry {int(entries[0])})"
        )
    return problems


def device_levels(rgb: NDArray[np.integer], fmt: OutputFormat, x0: int = 0,
                  clut: NDArray[np.integer] | None = None) -> FloatArray:  # fmt: skip
    """What the device's DAC is asked for, per pixel and channel, 0..1 (16-bit where the
    device reads 16 bits; a 14-bit DAC then drops the 2 lowest): rgb8/rgb10/pseudo_gray drive
    each channel with its own byte; mono++/m16 drive all three with 256 R + G; color++/c48 a
    pair of columns per channel with 256 hi + lo (shape: half the columns); bits++ the CLUT's
    entry of each channel's index; the VideoSwitcher (one analogue signal) (r B + R)/(255 (r +
    1)) on all three."""
    p = np.asarray(rgb, dtype=np.int64)
    kind = fmt.kind
    if kind in (0, 2):
        return p / 255.0
    if kind == 1:
        return p / 1023.0
    if kind == 3:
        mono: FloatArray = (
            np.repeat(((p[..., 0] << 8) + p[..., 1])[..., None], 3, axis=-1) / 65535.0
        )
        return mono
    if kind == 4:
        start = (x0 + fmt.screen_x0) % 2
        hi, lo = p[:, start::2], p[:, start + 1 :: 2]
        n = min(hi.shape[1], lo.shape[1])
        return ((hi[:, :n] << 8) + lo[:, :n]) / 65535.0
    if kind == 5:
        if clut is None:
            raise OutputError("bits++ needs its CLUT to say what a pixel shows")
        c = np.asarray(clut, dtype=np.int64)
        c = np.repeat(c[:, None], 3, axis=1) if c.ndim == 1 else c
        entries: FloatArray = np.stack([c[p[..., k], k] for k in range(3)], axis=-1) / 65535.0
        return entries
    r = fmt.blue_to_red
    mixed = (r * p[..., 2] + p[..., 0]) / (255.0 * (r + 1))
    return np.repeat(mixed[..., None], 3, axis=-1)


def decode_levels(rgb: NDArray[np.integer], fmt: OutputFormat, x0: int = 0) -> NDArray[np.int64]:
    """The inverse of the formatter for the outputs that hold their level in the pixel (or a
    column pair): the level q of each pixel (pair). Raises OutputError on bytes no level
    gives (a pseudo-gray triplet off the ladder, a VideoSwitcher red over its ratio)."""
    p = np.asarray(rgb, dtype=np.int64)
    kind = fmt.kind
    if kind in (0, 1, 5):
        if np.any(p[..., 0] != p[..., 1]) or np.any(p[..., 0] != p[..., 2]):
            raise OutputError("a grey output's pixel has unequal channels")
        return p[..., 0].copy()
    if kind == 2:
        base = p.min(axis=-1)
        boost = p - base[..., None]
        table = {b: s for s, b in enumerate(PSEUDO_GRAY_BOOSTS)}
        keys = boost[..., 0] * 4 + boost[..., 1] * 2 + boost[..., 2]
        lookup = np.full(8, -1, dtype=np.int64)
        for b, s in table.items():
            lookup[b[0] * 4 + b[1] * 2 + b[2]] = s
        if np.any(boost > 1) or np.any(lookup[np.minimum(keys, 7)] < 0):
            raise OutputError("a pixel's channels are not a pseudo-grey step")
        steps: NDArray[np.int64] = 7 * base + lookup[keys]
        return steps
    if kind == 3:
        if np.any(p[..., 2] != 0):
            raise OutputError("Mono++/M16 holds blue at 0 (an overlay index otherwise)")
        return (p[..., 0] << 8) + p[..., 1]
    if kind == 4:
        start = (x0 + fmt.screen_x0) % 2
        hi, lo = p[:, start::2, 0], p[:, start + 1 :: 2, 0]
        n = min(hi.shape[1], lo.shape[1])
        return (hi[:, :n] << 8) + lo[:, :n]
    r = fmt.blue_to_red
    if np.any(p[..., 1] != 0) or np.any((p[..., 2] < 255) & (p[..., 0] >= r)):
        raise OutputError("a VideoSwitcher pixel's red is at or over its ratio below full blue")
    return r * p[..., 2] + p[..., 0]
