"""Display encoding: the transfer functions and a measured calibration table."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import colour
import numpy as np
import pytest

from quadprobe.stimuli.colour import (
    LUT_SIZE,
    PACKAGED_EOTFS,
    CalibrationError,
    DisplayEncoding,
    load_lut,
    packaged_lut,
    write_packaged_luts,
)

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


# -- the LUT the GLSL kernel samples ---------------------------------------------------------


@pytest.mark.parametrize("eotf", PACKAGED_EOTFS)
def test_packaged_luts_are_colour_sciences_values_bit_for_bit(eotf: str) -> None:
    """The shipped table is what the installed colour-science computes now, every bit.

    If colour-science changes a transfer function this fails: run tools/generate_luts.py.
    """
    shipped = packaged_lut(eotf)
    assert shipped is not None and shipped.shape == (LUT_SIZE,)
    computed = DisplayEncoding(eotf).compute_lut(LUT_SIZE)  # type: ignore[arg-type]
    assert computed.dtype == shipped.dtype == np.float32
    np.testing.assert_array_equal(shipped.view(np.uint32), computed.view(np.uint32))
    # and the table is the inverse EOTF at u^4 (so the test above compares the right thing)
    u = np.linspace(0.0, 1.0, LUT_SIZE)
    decode = colour.cctf_decoding if eotf == "sRGB" else None
    back = (
        decode(shipped.astype(np.float64), function="sRGB")
        if decode is not None
        else colour.models.eotf_BT1886(shipped.astype(np.float64))
    )
    np.testing.assert_allclose(back, u**4, atol=2e-7)  # float32 code values: 6e-8 relative


def test_lut_is_built_once_and_shared_read_only() -> None:
    enc = DisplayEncoding("gamma", gamma=2.4)
    first = enc.lut()
    assert enc.lut() is first and DisplayEncoding("gamma", gamma=2.4).lut() is first
    assert not first.flags.writeable
    np.testing.assert_array_equal(first, enc.compute_lut())
    assert DisplayEncoding("gamma", gamma=2.2).lut() is not first
    small = DisplayEncoding("sRGB").lut(64)  # not shipped at this size: computed
    np.testing.assert_array_equal(small, DisplayEncoding("sRGB").compute_lut(64))


def test_shader_codes_of_srgb_need_no_colour_science_import() -> None:
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from quadprobe.stimuli.colour import DisplayEncoding\n"
        "enc = DisplayEncoding('sRGB')\n"
        "print(enc.shader_code(np.array([0.0, 0.2140, 1.0])).tolist(), 'colour' in sys.modules)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    # 0.2140 relative luminance is sRGB code 127.5 / 255 to four digits: 127 or 128
    codes, imported = done.stdout.rsplit(" ", 1)
    assert imported.strip() == "False"
    assert codes in ("[0.0, 127.0, 255.0]", "[0.0, 128.0, 255.0]")
    assert codes == str(DisplayEncoding("sRGB").shader_code(np.array([0.0, 0.2140, 1.0])).tolist())


def test_a_damaged_packaged_table_is_refused(tmp_path: Path) -> None:
    write_packaged_luts(tmp_path)
    assert packaged_lut("sRGB", tmp_path) is not None
    data = bytearray((tmp_path / f"sRGB-{LUT_SIZE}.f32").read_bytes())
    data[100] ^= 1
    (tmp_path / f"sRGB-{LUT_SIZE}.f32").write_bytes(bytes(data))
    with pytest.raises(RuntimeError, match="does not match its manifest"):
        packaged_lut("sRGB", tmp_path)
    assert packaged_lut("gamma", tmp_path) is None  # computed with NumPy, never shipped


def test_manifest_names_the_colour_science_version_that_computed_it() -> None:
    folder = Path(__file__).resolve().parent.parent / "stimuli" / "luts"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert set(manifest["tables"]) == set(PACKAGED_EOTFS)
    assert isinstance(manifest["colour_science"], str) and manifest["colour_science"]


def test_a_gain_scales_the_luminance_before_encoding() -> None:
    """An anaglyph channel's encoding: the code that shows gain x L, its own LUT."""
    base, half = DisplayEncoding("sRGB"), DisplayEncoding("sRGB", gain=0.5)
    np.testing.assert_array_equal(half.encode(LUM), base.encode(LUM * 0.5))
    assert half.key() != base.key()
    np.testing.assert_array_equal(half.lut(), half.compute_lut())  # computed, not the shipped table
    assert half.lut()[-1] == np.float32(base.encode(np.array([0.5]))[0])
