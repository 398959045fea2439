"""Display encoding: the transfer functions and a measured calibration table."""

from __future__ import annotations

from pathlib import Path

import colour
import numpy as np
import pytest

from quadprobe.stimuli.colour import CalibrationError, DisplayEncoding, load_lut

LUM = np.linspace(0.0, 1.0, 101)


def test_srgb_and_bt1886_are_colour_sciences_inverse_eotfs() -> None:
    """Encoding then the display's EOTF gives back the luminance (to float rounding)."""
    v = DisplayEncoding("sRGB").encode(LUM)
    np.testing.assert_allclose(colour.cctf_decoding(v, function="sRGB"), LUM, atol=1e-12)
    v = DisplayEncoding("BT.1886").encode(LUM)
    np.testing.assert_allclose(colour.models.eotf_BT1886(v), LUM, atol=1e-12)


def test_gamma_encoding_and_8_bit_rounding() -> None:
    enc = DisplayEncoding("gamma", gamma=2.0)
    np.testing.assert_allclose(enc.encode(np.array([0.25, 1.0])), [0.5, 1.0], rtol=1e-15)
    assert enc.to_8bit(np.array([0.25]))[0] == 128  # 127.5 rounds to even


def test_measured_table_is_inverted(tmp_path: Path) -> None:
    # a display with luminance 0.5 + 99.5 (V/255)^2.2 cd/m^2, measured every 15 code values
    codes = np.arange(0, 256, 15).astype(float)
    codes[-1] = 255.0
    cd = 0.5 + 99.5 * (codes / 255.0) ** 2.2
    path = tmp_path / "lut.csv"
    path.write_text(
        "# code, cd/m^2\n" + "\n".join(f"{c:g},{v!r}" for c, v in zip(codes, cd, strict=True))
    )
    enc = load_lut(path)
    # relative luminance L = cd / max at the measured codes maps back to them
    rel = cd / cd[-1]
    np.testing.assert_allclose(enc.encode(rel) * 255.0, codes, atol=1e-9)
    assert enc.encode(np.array([0.0]))[0] == 0.0 and enc.encode(np.array([1.0]))[0] == 1.0
    # below the black level (0.5 cd/m^2 of 100) the lowest code is the best the display can do
    assert enc.encode(np.array([0.001]))[0] == 0.0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0,1.0\n128,50.0\n255,40.0\n", "must rise"),
        ("0,1.0\n", "two rows"),
        ("zero,one\n", "cannot read"),
    ],
)
def test_bad_tables(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "lut.csv"
    path.write_text(text)
    with pytest.raises(CalibrationError, match=message):
        load_lut(path)
