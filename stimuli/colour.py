"""Encoding relative luminance for the display, built on colour-science.

Shading is computed in linear relative luminance (0..1 of the display's maximum); a display
shows code value V with luminance EOTF(V). Encoding inverts the EOTF: sRGB (IEC 61966-2-1),
ITU-R BT.1886, a pure power law, or a measured table of code value to cd/m^2 inverted by
monotonic interpolation.

The GLSL kernel encodes through a 1D LUT (`DisplayEncoding.lut`). For sRGB and BT.1886 at the
kernel's size that table ships as package data (`quadprobe.stimuli.luts`), computed by
colour-science with `tools/generate_luts.py`; a test recomputes it with the installed
colour-science and requires every entry to be bit-identical. So drawing a stimulus needs no
import of colour-science (which loads its plotting package and matplotlib: about a second),
while colour-science still computes every code value, both in the table and in `encode`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

FloatArray = NDArray[np.float64]


#: Entries of the display LUT texture (sampled at L^(1/4)).
LUT_SIZE = 4096

#: The transfer functions whose LUT comes from colour-science and ships as package data.
PACKAGED_EOTFS: tuple[Literal["sRGB", "BT.1886"], ...] = ("sRGB", "BT.1886")

#: LUTs built in this process, by encoding key and size (a table is never rebuilt).
_LUT_MEMO: dict[tuple[object, ...], NDArray[np.float32]] = {}


class CalibrationError(ValueError):
    """A calibration table cannot be used: unreadable, not monotonic, or too small."""


@dataclass(frozen=True)
class DisplayEncoding:
    """How relative luminance maps to 8-bit code values on one display."""

    eotf: Literal["sRGB", "BT.1886", "gamma", "lut"]
    gamma: float = 2.2
    table_codes: FloatArray | None = None
    table_relative: FloatArray | None = None
    #: the luminance is scaled by this before encoding (an anaglyph channel's gain)
    gain: float = 1.0
    #: True: frames hold the drive value unrounded (float32), for an output formatter to round
    #: at the output's depth (`quadprobe.stimuli.output`); False: 8-bit code values
    drive: bool = False

    def encode(self, luminance: FloatArray) -> FloatArray:
        """Return normalised code values in [0, 1] that show the given relative luminance
        (times `gain`)."""
        lum = np.clip(np.asarray(luminance, dtype=np.float64) * self.gain, 0.0, 1.0)
        if self.eotf == "sRGB":
            import colour  # imported here: colour-science takes a second to import

            return np.asarray(colour.cctf_encoding(lum, function="sRGB"), dtype=np.float64)
        if self.eotf == "BT.1886":
            import colour

            return np.asarray(colour.models.eotf_inverse_BT1886(lum), dtype=np.float64)
        if self.eotf == "gamma":
            return np.asarray(lum ** (1.0 / self.gamma), dtype=np.float64)
        assert self.table_codes is not None and self.table_relative is not None
        return np.asarray(np.interp(lum, self.table_relative, self.table_codes) / 255.0)

    def to_8bit(self, luminance: FloatArray) -> NDArray[np.uint8]:
        """Return 8-bit code values (rounded to nearest) for relative luminance."""
        return np.round(self.encode(luminance) * 255.0).astype(np.uint8)

    def curve_key(self) -> tuple[object, ...]:
        """Return a hashable identity of the curve this encoding inverts (what its LUT holds:
        whether frames keep drive values or codes does not change it)."""
        table: tuple[bytes, ...] = ()
        if self.table_codes is not None and self.table_relative is not None:
            table = (self.table_codes.tobytes(), self.table_relative.tobytes())
        return (self.eotf, self.gamma, self.gain, *table)

    def key(self) -> tuple[object, ...]:
        """Return a hashable identity of this encoding (for caching its LUT texture)."""
        return (*self.curve_key(), self.drive)

    def lut(self, size: int = LUT_SIZE) -> NDArray[np.float32]:
        """Return the 1D LUT of normalised code values at relative luminance u^4, u in [0, 1].

        Sampling at L^(1/4) keeps the table smooth where the inverse EOTF is steep (near
        black), so linear interpolation between entries stays within 0.05 code values.
        Built once per encoding and size in a process; sRGB and BT.1886 at `LUT_SIZE` are read
        from the package's tables (colour-science's values, see the module's docstring). The
        returned array is read-only: it is shared.
        """
        key = (*self.curve_key(), size)
        table = _LUT_MEMO.get(key)
        if table is None:
            packaged = packaged_lut(self.eotf) if size == LUT_SIZE and self.gain == 1.0 else None
            table = packaged if packaged is not None else self.compute_lut(size)
            table.setflags(write=False)
            _LUT_MEMO[key] = table
        return table

    def compute_lut(self, size: int = LUT_SIZE) -> NDArray[np.float32]:
        """Return the LUT of `lut` computed now (through colour-science for sRGB and BT.1886)."""
        u = np.linspace(0.0, 1.0, size)
        return self.encode(u**4).astype(np.float32)

    def shader_drive(self, luminance: FloatArray) -> NDArray[np.float32]:
        """Return the drive values the GLSL kernel computes (float32, as it does): the LUT
        interpolated at L^(1/4), before any rounding. NaN is taken as 0 here (the kernel's
        shading never gives one)."""
        table = self.lut()
        n = table.size
        lum = np.nan_to_num(np.asarray(luminance, dtype=np.float32), nan=0.0)
        u = np.sqrt(np.sqrt(np.clip(lum, np.float32(0.0), np.float32(1.0))))
        pos = u * np.float32(n - 1)
        i0 = np.floor(pos).astype(np.int64)
        i1 = np.minimum(i0 + 1, n - 1)
        w = pos - i0.astype(np.float32)
        out: NDArray[np.float32] = table[i0] * (np.float32(1.0) - w) + table[i1] * w
        return out

    def shader_code(self, luminance: FloatArray, *, dither: bool = False) -> FloatArray:
        """Return the 8-bit code values the GLSL kernel writes, computed the same way in float32.

        Without dithering: the LUT interpolated at L^(1/4), rounded to nearest. (The shader's
        ordered dither depends on the pixel, so only the undithered value is mirrored here.)
        """
        if dither:
            raise ValueError(
                "the dithered code depends on the pixel position; mirror only undithered"
            )
        code = self.shader_drive(luminance) * np.float32(255.0)
        return np.asarray(np.clip(np.floor(code + np.float32(0.5)), 0, 255), dtype=np.float64)

    def shader_value(self, luminance: FloatArray) -> FloatArray:
        """Return what the kernel writes to a frame for a luminance: the drive value with
        `drive`, else the code value / 255 (how the overlays draw their grey levels)."""
        if self.drive:
            return np.asarray(self.shader_drive(luminance), dtype=np.float64)
        return self.shader_code(luminance) / 255.0


def packaged_lut(eotf: str, folder: Traversable | None = None) -> NDArray[np.float32] | None:
    """Return the shipped LUT of a transfer function at `LUT_SIZE`, or None if none ships.

    The manifest names each table's file, size and sha256; a file that does not match its
    manifest entry is refused (an error, not a silent recomputation: the install is damaged).
    `folder` is the package's `quadprobe.stimuli.luts` unless given.
    """
    if eotf not in PACKAGED_EOTFS:
        return None
    if folder is None:
        from importlib import resources  # here: validation never reads a table

        folder = resources.files("quadprobe.stimuli.luts")
    manifest = json.loads(folder.joinpath("manifest.json").read_text(encoding="utf-8"))
    entry = manifest["tables"].get(eotf)
    if entry is None or entry["size"] != LUT_SIZE:
        return None
    import hashlib

    data = folder.joinpath(entry["file"]).read_bytes()
    if hashlib.sha256(data).hexdigest() != entry["sha256"]:
        raise RuntimeError(
            f"quadprobe's packaged LUT {entry['file']} does not match its manifest: "
            "reinstall quadprobe, or run tools/generate_luts.py in a source checkout"
        )
    table = np.frombuffer(data, dtype="<f4").astype(np.float32)
    if table.size != LUT_SIZE:
        raise RuntimeError(f"quadprobe's packaged LUT {entry['file']} has {table.size} entries")
    return table


def write_packaged_luts(folder: Path) -> dict[str, object]:
    """Compute the shipped LUTs with colour-science and write them and their manifest."""
    import hashlib

    import colour

    tables: dict[str, object] = {}
    for eotf in PACKAGED_EOTFS:
        table = DisplayEncoding(eotf).compute_lut(LUT_SIZE)
        data = table.astype("<f4").tobytes()
        name = f"{eotf}-{LUT_SIZE}.f32"
        (folder / name).write_bytes(data)
        tables[eotf] = {
            "file": name,
            "size": LUT_SIZE,
            "sha256": hashlib.sha256(data).hexdigest(),
            "sampling": "normalised code value at relative luminance u^4, u = linspace(0, 1)",
            "dtype": "float32, little-endian",
        }
    manifest: dict[str, object] = {"colour_science": colour.__version__, "tables": tables}
    text = json.dumps(manifest, indent=2) + "\n"
    (folder / "manifest.json").write_text(text, encoding="utf-8")
    return manifest


def load_lut(path: Path, max_luminance_cd_m2: float | None = None) -> DisplayEncoding:
    """Return the encoding of a measured table: CSV rows of code value, luminance in cd/m^2.

    Code values are on the 8-bit scale, 0 to 255; fractions (a table written for an output
    beyond 8 bits, `quadprobe calibrate --output`) are kept.

    Relative luminance L stands for L * `max_luminance_cd_m2` (default: the table's brightest
    entry); values below the display's black level get the lowest code.

    Raises
    ------
    CalibrationError
        If the file cannot be read, has fewer than two rows, luminance does not rise strictly
        with code value (it could not be inverted), or the table does not reach the requested
        maximum luminance.
    """
    try:
        table = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    except (OSError, ValueError) as exc:
        raise CalibrationError(f"{path}: cannot read calibration table: {exc}") from None
    if table.shape[0] < 2 or table.shape[1] != 2:
        raise CalibrationError(
            f"{path}: needs rows of 'code value, cd/m^2' (two columns, two rows or more)"
        )
    code, cd = table[:, 0], table[:, 1]
    if not np.all(np.isfinite(table)):
        raise CalibrationError(f"{path}: every code value and luminance must be a finite number")
    outside = code[(code < 0) | (code > 255)]
    if outside.size:
        raise CalibrationError(
            f"{path}: code value {outside[0]:g} is not from 0 to 255: the table gives codes on "
            "the 8-bit scale (a table measured on a 10-bit scale, 0-1023, must be given as "
            "code / 1023 x 255; fractions are kept, for outputs beyond 8 bits)"
        )
    if np.unique(code).size != code.size:
        twice = code[np.flatnonzero(np.diff(np.sort(code)) == 0)[0]]
        raise CalibrationError(f"{path}: code value {twice:g} appears twice; give each once")
    if np.any(cd < 0):
        raise CalibrationError(f"{path}: luminance {cd[cd < 0][0]:g} cd/m^2 is negative")
    order = np.argsort(code)
    code, cd = code[order], cd[order]
    if np.any(np.diff(cd) <= 0):
        bad = int(np.flatnonzero(np.diff(cd) <= 0)[0])
        raise CalibrationError(
            f"{path}: luminance must rise with code value, but {cd[bad + 1]} cd/m^2 at code "
            f"{code[bad + 1]:g} does not exceed {cd[bad]} at {code[bad]:g}"
        )
    peak = float(cd[-1]) if max_luminance_cd_m2 is None else float(max_luminance_cd_m2)
    if peak > cd[-1] * (1 + 1e-9):
        raise CalibrationError(
            f"{path}: the table reaches {cd[-1]:g} cd/m^2 at most, below the display's "
            f"max_luminance_cd_m2 of {peak:g}"
        )
    return DisplayEncoding("lut", table_codes=code, table_relative=cd / peak)
