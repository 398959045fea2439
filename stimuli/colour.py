"""Encoding relative luminance for the display, built on colour-science.

Shading is computed in linear relative luminance (0..1 of the display's maximum); a display
shows code value V with luminance EOTF(V). Encoding inverts the EOTF: sRGB (IEC 61966-2-1),
ITU-R BT.1886, a pure power law, or a measured table of code value to cd/m^2 inverted by
monotonic interpolation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class CalibrationError(ValueError):
    """A calibration table cannot be used: unreadable, not monotonic, or too small."""


@dataclass(frozen=True)
class DisplayEncoding:
    """How relative luminance maps to 8-bit code values on one display."""

    eotf: Literal["sRGB", "BT.1886", "gamma", "lut"]
    gamma: float = 2.2
    lut_code: FloatArray | None = None
    lut_relative: FloatArray | None = None

    def encode(self, luminance: FloatArray) -> FloatArray:
        """Return normalised code values in [0, 1] that show the given relative luminance."""
        lum = np.clip(np.asarray(luminance, dtype=np.float64), 0.0, 1.0)
        if self.eotf == "sRGB":
            import colour  # imported here: colour-science takes a second to import

            return np.asarray(colour.cctf_encoding(lum, function="sRGB"), dtype=np.float64)
        if self.eotf == "BT.1886":
            import colour

            return np.asarray(colour.models.eotf_inverse_BT1886(lum), dtype=np.float64)
        if self.eotf == "gamma":
            return np.asarray(lum ** (1.0 / self.gamma), dtype=np.float64)
        assert self.lut_code is not None and self.lut_relative is not None
        return np.interp(lum, self.lut_relative, self.lut_code) / 255.0

    def to_8bit(self, luminance: FloatArray) -> NDArray[np.uint8]:
        """Return 8-bit code values (rounded to nearest) for relative luminance."""
        return np.round(self.encode(luminance) * 255.0).astype(np.uint8)


def load_lut(path: Path) -> DisplayEncoding:
    """Return the encoding of a measured table: CSV rows of code value, luminance in cd/m^2.

    Raises
    ------
    CalibrationError
        If the file cannot be read, has fewer than two rows, or luminance does not rise strictly
        with code value (it could not be inverted).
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
    order = np.argsort(code)
    code, cd = code[order], cd[order]
    if np.any(np.diff(cd) <= 0):
        bad = int(np.flatnonzero(np.diff(cd) <= 0)[0])
        raise CalibrationError(
            f"{path}: luminance must rise with code value, but {cd[bad + 1]} cd/m^2 at code "
            f"{code[bad + 1]:g} does not exceed {cd[bad]} at {code[bad]:g}"
        )
    rel = (cd - cd[0]) / (cd[-1] - cd[0])
    return DisplayEncoding("lut", lut_code=code, lut_relative=rel)
