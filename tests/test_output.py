"""Output encodings beyond 8 bits: the formatter exact on every level, through EGL and OSMesa.

Ground truth: the rounding q = floor(v N + 1/2) is checked against exact rational arithmetic
(fractions) at the float32 values nearest each rounding boundary; every encoder's bytes on the
GPU are compared with the NumPy float64 reference (`quadprobe.stimuli.output`) on a 256 x 256
ramp of all 65,536 levels, at even and odd offsets in the window, after a calibration table,
and for NaN, negative and over-range values. 0 mismatches is the only tolerance: both sides
are integer results of the same rule.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from quadprobe.benchmarks.cases import TYPE_CASES
from quadprobe.benchmarks.output import distinct_luminances
from quadprobe.stimuli.colour import DisplayEncoding, load_lut
from quadprobe.stimuli.gl.context import headless_context
from quadprobe.stimuli.gl.output_check import format_image
from quadprobe.stimuli.gl.renderer import GLRenderer
from quadprobe.stimuli.output import (
    OUTPUT_MODES,
    TLOCK_PIXELS,
    OutputError,
    OutputFormat,
    check_tlock_row,
    decode_levels,
    device_levels,
    pack_level,
    quantize,
    tlock_row,
)
from quadprobe.stimuli.scene import Scene, SceneSurface

ROOT = Path(__file__).resolve().parent.parent
FORMATTED = OUTPUT_MODES[1:]
RAMP = (np.arange(65536, dtype=np.float64) / 65535.0).astype(np.float32).reshape(256, 256)


@pytest.fixture(scope="module", params=["egl", "osmesa"])
def ctx(request):
    context = headless_context(request.param)
    assert context.backend == request.param
    yield context.ctx
    context.release()


def _fmt(mode: str) -> OutputFormat:
    return OutputFormat(mode, columns="average" if mode == "c48" else "subsample")  # type: ignore[arg-type]


def _drawn(ctx, fmt: OutputFormat, img: np.ndarray, dx: int, dy: int, clut=None) -> np.ndarray:
    """Format `img` (rows top first) into a window 2 px larger each way, its texel (0, 0) at
    window pixel (dx, dy) from the bottom left; return the window's bytes, rows top first."""
    return format_image(ctx, fmt, img.astype(np.float32), dx, dy, clut)


def _image_part(got: np.ndarray, h: int, w: int, dx: int, dy: int) -> np.ndarray:
    top = got.shape[0] - dy - h
    return got[top : top + h, dx : dx + w]


# -- the rounding, against exact arithmetic ---------------------------------------------------


def _exact(v: float, n: int) -> int:
    if v != v or v < 0:
        return 0
    return int(Fraction(min(v, 1.0)) * n + Fraction(1, 2)) if v < 1 else n


@pytest.mark.parametrize("n", [255, 1023, 1785, 65535, 255 * 129, 255 * 256])
def test_rounding_equals_exact_arithmetic_at_every_boundary(n: int) -> None:
    """The float32 values nearest each boundary (m + 1/2) / N, 3 either side: float64 gives
    the exact rational result for every one of them (the module's argument, checked)."""
    m = np.arange(n)
    centre = ((m + 0.5) / n).astype(np.float32)
    around = [centre]
    lo = hi = centre
    for _ in range(3):
        lo = np.nextafter(lo, np.float32(0))
        hi = np.nextafter(hi, np.float32(1))
        around += [lo, hi]
    v = np.concatenate(around)
    got = quantize(v, n)
    pick = np.random.default_rng(n).choice(v.size, size=min(v.size, 4000), replace=False)
    for i in pick:
        assert got[i] == _exact(float(v[i]), n), float(v[i])
    # and in bulk: exactly the float64 product's rounding (40 bits, exact), boundaries included
    exact = np.floor(v.astype(np.float64) * n + 0.5)
    assert np.array_equal(got, exact.astype(np.int64))


def test_rounding_clamps_nan_negative_and_over_range() -> None:
    special = np.array([np.nan, -np.nan, -0.0, -1e-30, -1.0, -np.inf, 1.0, 1.0000001, 7.0,
                        np.inf, 0.0, 1e-45, 2.0**-17], dtype=np.float32)  # fmt: skip
    assert quantize(special, 65535).tolist() == [0, 0, 0, 0, 0, 0, 65535, 65535, 65535, 65535,
                                                 0, 0, 0]  # fmt: skip


def test_pseudo_gray_ladder_is_monotone_in_luminance() -> None:
    """The 1786 steps rise in luminance under Rec. 709 and Rec. 601 weights, and decode back."""
    fmt = OutputFormat("pseudo_gray")
    q = np.arange(fmt.levels + 1)
    rgb = pack_level(q, "pseudo_gray")
    assert rgb.max() == 255 and rgb.min() == 0
    for weights in ((0.2126, 0.7152, 0.0722), (0.299, 0.587, 0.114)):
        assert np.all(np.diff(rgb @ np.array(weights)) > 0)
    assert np.array_equal(decode_levels(rgb, fmt), q)


def test_videoswitcher_splits_as_the_box_mixes() -> None:
    """(r B + R) / (255 (r + 1)) is the level's share of the top: the box's mix, exactly."""
    fmt = OutputFormat("videoswitcher", blue_to_red=128)
    q = np.arange(fmt.levels + 1)
    rgb = pack_level(q, "videoswitcher", 128)
    assert rgb[..., 0].max() <= 255 and rgb[..., 2].max() == 255 and rgb[..., 1].max() == 0
    assert np.array_equal(128 * rgb[..., 2] + rgb[..., 0], q)
    assert np.array_equal(decode_levels(rgb, fmt), q)
    with pytest.raises(OutputError, match="blue_to_red"):
        OutputFormat("videoswitcher", blue_to_red=300)


def test_tlock_row_follows_the_manual() -> None:
    clut = np.arange(256) * 257
    row = tlock_row(clut)
    assert row.shape == (TLOCK_PIXELS, 3) == (524, 3)
    assert row[0].tolist() == [36, 106, 133] and row[7].tolist() == [34, 159, 208]
    assert row[8:12].max() == 0
    assert row[12].tolist() == [0, 0, 0] and row[14].tolist() == [1, 1, 1]  # entry 1 = 257
    assert row[15].tolist() == [1, 1, 1] and row[523].tolist() == [255, 255, 255]
    assert check_tlock_row(row, clut) == []
    with pytest.raises(OutputError, match="65535"):
        tlock_row(np.full(256, 70000))


# -- every encoder on the GPU ---------------------------------------------------------------


@pytest.mark.parametrize("mode", [m for m in FORMATTED if m != "bits++"])
def test_every_level_exact_at_even_and_odd_offsets(ctx, mode: str) -> None:
    """All 65,536 levels of a 256 x 256 ramp (color++/c48: each in a pair of columns),
    formatted at window offsets (0, 0), (1, 0), (0, 1), (1, 1): 0 mismatches."""
    fmt = _fmt(mode)
    img = np.repeat(RAMP, 2, axis=1) if fmt.kind == 4 else RAMP
    h, w = img.shape
    for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        got = _image_part(_drawn(ctx, fmt, img, dx, dy), h, w, dx, dy)
        want = fmt.encode(img, x0=dx)
        assert int(np.any(got != want, axis=-1).sum()) == 0, (mode, dx, dy)
        if fmt.kind == 4 and dx % 2:
            continue  # the ramp's pairs straddle the screen's: the bytes are checked above
        levels = decode_levels(got, fmt, x0=dx)
        # every level the output has is there, each where the ramp puts it
        assert np.array_equal(np.unique(levels), np.unique(quantize(img, fmt.levels)))


def test_color_pairs_follow_the_screen_columns(ctx) -> None:
    """A window whose left edge is at an odd screen column pairs its columns 1-2, 3-4...: the
    high bytes land on the even screen columns, as the device reads them."""
    fmt = OutputFormat("color++", screen_x0=1)
    img = np.repeat(RAMP[:16], 2, axis=1)[:, 1:-1]
    got = _image_part(_drawn(ctx, fmt, img, 0, 0), *img.shape, 0, 0)
    assert np.array_equal(got, fmt.encode(img, x0=0))
    assert np.array_equal(got[:, 1, 0], (quantize(img[:, 1], 65535) >> 8))


def test_bits_plus_plus_indices_and_every_clut_value(ctx) -> None:
    """bits++: the image's indices exact, and the top row's T-Lock line exact for 256 CLUTs
    that together send all 65,536 values."""
    fmt = OutputFormat("bits++")
    h, w = 64, TLOCK_PIXELS
    img = np.tile(RAMP.ravel(), 3)[: h * w].reshape(h, w)
    for r in range(256):
        clut = np.arange(256) * 256 + r
        got = _drawn(ctx, fmt, img, 0, 0, clut=clut)
        assert check_tlock_row(got[0], clut) == [], r
        if r in (0, 255):
            part = _image_part(got, h, w, 0, 0)[1:]  # the top row is the T-Lock line
            assert np.array_equal(part, fmt.encode(img, clut=clut)[1:])


@pytest.mark.parametrize("mode", ["mono++", "rgb10", "pseudo_gray", "color++", "videoswitcher"])
def test_exact_after_the_calibration_table(ctx, tmp_path, mode: str) -> None:
    """A luminance ramp of 65,536 values through a measured table (the kernel's LUT, mirrored
    in float32) and then the formatter: 0 mismatches with the reference."""
    table = tmp_path / "table.csv"
    codes = np.arange(0, 256, 15)
    table.write_text("".join(f"{c},{0.4 + 120 * (c / 255) ** 2.3:.6f}\n" for c in codes))
    enc = load_lut(table)
    enc = DisplayEncoding(enc.eotf, table_codes=enc.table_codes,
                          table_relative=enc.table_relative, drive=True)  # fmt: skip
    drive = enc.shader_drive(RAMP.astype(np.float64))
    fmt = _fmt(mode)
    img = np.repeat(drive, 2, axis=1) if fmt.kind == 4 else drive
    got = _image_part(_drawn(ctx, fmt, img, 1, 1), *img.shape, 1, 1)
    assert int(np.any(got != fmt.encode(img, x0=1), axis=-1).sum()) == 0


@pytest.mark.parametrize("mode", FORMATTED)
def test_nan_negative_and_over_range_are_clamped(ctx, mode: str) -> None:
    """NaN and every negative value show level 0, 1 and over show the top: as the reference."""
    special = np.array([np.nan, -np.nan, -0.0, -1e-30, -1.0, -np.inf, 1.0, 1.0000001, 7.0,
                        np.inf, 0.0, 1e-45, 2.0**-17, np.float32(1) - np.float32(2**-24)],
                       dtype=np.float32)  # fmt: skip
    fmt = _fmt(mode)
    img = np.tile(np.repeat(special, 2), (4, 40))[:, :TLOCK_PIXELS]
    clut = np.arange(256) * 257 if fmt.kind == 5 else None
    got = _image_part(_drawn(ctx, fmt, img, 0, 0, clut=clut), *img.shape, 0, 0)
    want = fmt.encode(img, clut=clut)
    start = 1 if fmt.kind == 5 else 0
    assert np.array_equal(got[start:], want[start:])
    top = quantize(special, fmt.levels)
    assert top.tolist()[:6] == [0] * 6 and top.tolist()[6:10] == [fmt.levels] * 4


def test_the_tlock_check_catches_dithering(ctx) -> None:
    """Negative control: the T-Lock line read back is exact; the same line after a simulated
    temporal dither (+1 on a seeded 2% of bytes, as a GPU or OS dithering 10 to 8 bits does)
    or a gamma table a code off identity fails the check."""
    fmt = OutputFormat("bits++")
    clut = np.round(65535 * (np.arange(256) / 255) ** (1 / 2.2)).astype(np.int64)
    got = _drawn(ctx, fmt, np.full((8, TLOCK_PIXELS), 0.5, dtype=np.float32), 0, 0, clut=clut)
    row = got[0]
    assert check_tlock_row(row, clut) == []
    rng = np.random.default_rng(3)
    dithered = np.minimum(row + (rng.random(row.shape) < 0.02), 255)
    problems = check_tlock_row(dithered, clut)
    assert problems and "CLUT entr" in problems[-1]
    gamma_off = row.copy()
    gamma_off[gamma_off == 200] = 199
    assert check_tlock_row(gamma_off, clut) != []
    code_only = row.copy()
    code_only[3, 0] ^= 1
    assert "unlock code" in check_tlock_row(code_only, clut)[0]


# -- the levels a display shows: through the emulated DAC ------------------------------------


@pytest.mark.parametrize(
    ("mode", "dac_bits", "levels"),
    [("pseudo_gray", 8, 1786), ("rgb10", 10, 1024), ("mono++", 14, 16384), ("m16", 16, 65536),
     ("c48", 16, 65536), ("videoswitcher", 16, 255 * 129 + 1)],
)  # fmt: skip
def test_distinct_levels_through_the_emulated_dac(ctx, mode: str, dac_bits: int,
                                                  levels: int) -> None:  # fmt: skip
    """The GPU's bytes for the 65,536-level ramp, read as the device reads them, through a
    display model's DAC: 1786 for pseudo-grey on 8-bit channels, 1024 at 10 bits, 16,384 on a
    14-bit Bits# DAC, 65,536 on a 16-bit VPixx DAC (the VideoSwitcher: 255 x 129 + 1)."""
    fmt = _fmt(mode)
    img = np.repeat(RAMP, 2, axis=1) if fmt.kind == 4 else RAMP
    got = _image_part(_drawn(ctx, fmt, img, 0, 0), *img.shape, 0, 0)
    dac = device_levels(got, fmt)
    assert distinct_luminances(dac, dac_bits) == levels


def test_eight_bits_after_a_calibration_lose_levels_that_mono_keeps() -> None:
    """Why beyond 8 bits: through a gamma-2.2 calibration, the luminances below 10 % of the
    maximum get the codes up to 255 x 0.1^(1/2.2) = 89.5: 91 levels at 8 bits (0 to 90), and
    16,383 x 0.351 = 5,753 on a 14-bit DAC (a dense sample of them finds over 5,000)."""
    enc = DisplayEncoding("gamma", gamma=2.2, drive=True)
    lum = np.linspace(0.0, 0.1, 200001)
    drive = enc.shader_drive(lum)
    eight = np.unique(quantize(drive, 255)).size
    mono = np.unique(quantize(drive, 65535) >> 2).size
    assert eight == 91 and 5000 < mono <= 5754


# -- the kernel's final step ----------------------------------------------------------------


@pytest.mark.parametrize("display", ["fragment", "compute"])
def test_kernel_drive_values_equal_their_numpy_mirror(ctx, display: str) -> None:
    """The kernel's final step (the LUT, unrounded) bit for bit as `shader_drive` computes it
    from the G-buffer's luminance; then formatted, the frame is the reference's."""
    gl = GLRenderer(ctx, display=display)
    case = TYPE_CASES[1]
    scene = Scene("e", (SceneSurface(case.quadric()),))
    enc = DisplayEncoding("sRGB", drive=True)
    for precision in ("fp32", "fp64"):
        drive = gl.drive(scene, case.camera, enc, precision=precision)
        lum = gl.gbuffer(scene, case.camera, precision=precision).full("luminance")
        assert np.array_equal(drive, enc.shader_drive(lum))
    fmt = OutputFormat("mono++")
    got = _image_part(_drawn(ctx, fmt, drive, 0, 0), *drive.shape, 0, 0)
    assert np.array_equal(decode_levels(got, fmt), quantize(enc.shader_drive(lum), 65535))
    with pytest.raises(ValueError, match="drive"):
        gl.image(scene, case.camera, enc)


# -- sessions: the composer, the headless window, the experiment file ---------------------------


def _demo(tmp_path, output: str) -> Path:
    text = (ROOT / "experiments" / "demo.yaml").read_text()
    text = text.replace("  background_luminance: 0.05\n",
                        f"  background_luminance: 0.05\n  output: {output}\n")  # fmt: skip
    path = tmp_path / "demo.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("mode", ["mono++", "rgb10", "bits++", "c48"])
def test_session_frames_are_formatted_drive_values(ctx, tmp_path, mode: str) -> None:
    """A session's frame on the headless window, decoded as the device reads it: the stimulus
    is the kernel's drive values rounded at the output's depth (bits++: the linear index and
    the calibration in the top row's CLUT), the probe dot its luminance's level, the text page
    the background's."""
    from quadprobe.config import build_experiment
    from quadprobe.session.compositor import FrameComposer
    from quadprobe.session.machine import FrameSpec
    from quadprobe.session.windows import HeadlessWindow
    from quadprobe.stimuli.gl.precision import choose_precision
    from quadprobe.stimuli.output import bits_clut, output_encoding

    extra = ", columns: average" if mode == "c48" else ""
    exp, _ = build_experiment(_demo(tmp_path, f"{{mode: {mode}{extra}}}"), resolve=False)
    fmt = exp.display.output
    assert fmt.mode == mode and exp.display.record["output"]["mode"] == mode
    composer = FrameComposer(ctx, scenes=exp.scenes, camera=exp.camera, encoding=exp.encoding,
                             background_luminance=0.05, probe_luminance=1.0, dither=False,
                             output=fmt)  # fmt: skip
    window = HeadlessWindow(60.0, composer=composer)
    window.prepare("egg")
    window.draw(FrameSpec(scene_id="egg", phase="stimulus", probe_xy=(960.0, 540.0),
                          probe_radius_px=3.0))  # fmt: skip
    rgb = window.read_rgb()
    enc = output_encoding(exp.encoding, fmt)
    scene = exp.scenes["egg"]
    precision, _ = choose_precision(scene, exp.camera)
    with ctx:
        drive = GLRenderer(ctx).drive(scene, exp.camera, enc, precision=precision)
    clut = bits_clut(exp.encoding) if mode == "bits++" else None
    want = fmt.encode(drive, clut=clut)
    away = np.ones(drive.shape, dtype=bool)
    away[520:560, 940:980] = False  # the probe dot and its outline
    if mode == "bits++":
        away[0] = False
        assert check_tlock_row(rgb[0], clut) == []
    assert np.array_equal(rgb[away], want[away])
    dot = quantize(enc.shader_drive(np.array([1.0])), fmt.levels)[0]
    if fmt.kind == 4:
        assert decode_levels(rgb[540:541, 960:962], fmt)[0, 0] == dot
    else:
        assert decode_levels(rgb[540:541, 960:961], fmt)[0, 0] == dot
    window.draw(FrameSpec(phase="blank", text="A pause"))
    page = window.read_rgb()
    bg = quantize(enc.shader_drive(np.array([0.05])), fmt.levels)[0]
    levels = decode_levels(page[1:, :] if mode == "bits++" else page, fmt)
    assert np.mean(levels == bg) > 0.9  # the letters cover the rest


def test_bad_outputs_are_refused_with_their_reason(tmp_path) -> None:
    from quadprobe.config import build_experiment
    from quadprobe.errors import ConfigError

    cases = {
        "{mode: videoswitcher}": "blue_to_red",
        "{mode: mono++, blue_to_red: 128}": "blue_to_red applies to videoswitcher",
        "{mode: mono++, columns: average}": "columns applies to color++",
        "{mode: mono16}": "mode",
        "{mode: videoswitcher, blue_to_red: 0}": "blue_to_red",
    }
    for output, message in cases.items():
        with pytest.raises(ConfigError, match=message):
            build_experiment(_demo(tmp_path, output), resolve=False)
    dithered = _demo(tmp_path, "{mode: rgb10}")
    dithered.write_text(
        dithered.read_text().replace(
            "  output: {mode: rgb10}\n", "  output: {mode: rgb10}\n  dither: true\n"
        )
    )
    with pytest.raises(ConfigError, match="remove dither"):
        build_experiment(dithered, resolve=False)


def test_an_unset_output_leaves_the_session_identity_as_it_was(tmp_path) -> None:
    """Experiments written before outputs existed keep their fingerprint and sidecar record."""
    from quadprobe.config import build_experiment

    plain, _ = build_experiment(ROOT / "experiments" / "demo.yaml", resolve=False)
    assert "output" not in plain.display.record
    assert not any(k.startswith("display.output") for k in plain.fingerprint)
    mono, _ = build_experiment(_demo(tmp_path, "{mode: mono++}"), resolve=False)
    assert mono.fingerprint["display.output.mode"] == "mono++"


# -- check-output: the lab's own GL ---------------------------------------------------------


def test_check_output_is_exact_headless_and_reports_a_gl_that_is_not(monkeypatch) -> None:
    """`quadprobe check-output` on EGL: exact, exit 0. Negative control: the same check when
    the read-back is dithered (+1 on a seeded 1% of bytes, as a driver's dithering does) finds
    mismatches and exits 3."""
    from tests.cli_run import run

    code, out, err = run("check-output", str(ROOT / "experiments" / "demo.yaml"), "--output",
                         "color++", "--context", "egl")  # fmt: skip
    assert code == 0, err
    assert "| ramp at (1, 0) | 131,072 | 0 |" in out and "color++: exact" in out
    import quadprobe.stimuli.gl.output_check as oc

    real = oc.read_rgb
    rng = np.random.default_rng(5)

    def dithered(fbo, fmt, viewport=None):
        rgb = real(fbo, fmt, viewport)
        return np.minimum(rgb + (rng.random(rgb.shape) < 0.01), 255)

    monkeypatch.setattr(oc, "read_rgb", dithered)
    code, out, err = run("check-output", str(ROOT / "experiments" / "demo.yaml"), "--output",
                         "bits++", "--context", "egl")  # fmt: skip
    assert code == 3 and "NOT exact" in err
    assert "| T-Lock lines | 256 | 256 |" in out
