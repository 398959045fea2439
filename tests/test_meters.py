"""Light meters: the drivers speak each meter's dialect, on a pseudo-terminal, to an emulated
meter backed by a seeded display model; the model's physics against hand-derived values."""

from __future__ import annotations

import io
import math
import time

import numpy as np
import pytest
from scipy.stats import chi2

from quadprobe.meters import MeterError
from quadprobe.meters import minolta as minolta_mod
from quadprobe.meters.colorcal import ColorCal, from_fixed_point, to_fixed_point
from quadprobe.meters.emulator import PRIMARIES_XY, DisplayModel, EmulatedMeter, xyz_of
from quadprobe.meters.manual import ManualEntry
from quadprobe.meters.minolta import MeterRangeError, Minolta

WHITE = (1.0, 1.0, 1.0)


# -- the display model, by hand ----------------------------------------------------------------


def test_a_channel_follows_its_power_law_between_black_and_its_maximum() -> None:
    """With no pedestal and no black, L(V) = max V^gamma: at V = 0.5 and gamma 2.2 that is
    max / 2^2.2 (hand: 2^2.2 = 4.5948). With a pedestal b, L(0) = a + b^gamma and L(1) = max."""
    m = DisplayModel(gamma=(2.2, 2.4, 2.6), max_cd_m2=(20.0, 70.0, 10.0), pedestal=(0, 0, 0),
                     black_cd_m2=0.0, dac_bits=16)  # fmt: skip
    assert m.channel(0, 0.5) == pytest.approx(20.0 / 4.59479341998814, rel=1e-12)
    assert m.channel(2, 1.0) == pytest.approx(10.0, rel=1e-12)
    p = DisplayModel(gamma=(2.2,) * 3, max_cd_m2=(20.0, 70.0, 10.0), pedestal=(0.05,) * 3,
                     black_cd_m2=1.0)  # fmt: skip
    a0 = 1.0 * 20.0 / 100.0  # the red channel's share of the black
    assert p.channel(0, 0.0) == pytest.approx(a0 + 0.05**2.2, rel=1e-12)
    assert p.channel(0, 1.0) == pytest.approx(20.0, rel=1e-12)


def test_the_dac_quantises_and_dithering_mixes_the_two_nearest_levels() -> None:
    m = DisplayModel(pedestal=(0, 0, 0), black_cd_m2=0.0, dac_bits=8)
    # 0.3 of 255 is 76.5: the DAC shows level 76 or 77, never 76.5 (round half to even: 76)
    assert m.shown(1, 0.3) == pytest.approx(m.channel(1, 76 / 255), rel=1e-12)
    d = DisplayModel(pedestal=(0, 0, 0), black_cd_m2=0.0, dac_bits=8, dithering=True)
    mix = 0.5 * d.channel(1, 76 / 255) + 0.5 * d.channel(1, 77 / 255)
    assert d.shown(1, 0.3) == pytest.approx(mix, rel=1e-9)


def test_white_is_the_channels_sum_with_the_black_flare_ambient_and_warm_up() -> None:
    m = DisplayModel(max_cd_m2=(21.3, 71.5, 7.2), black_cd_m2=0.3, flare_cd_m2=0.05,
                     ambient_cd_m2=0.1, drift=0.1, drift_tau_s=600.0)  # fmt: skip
    m.show(WHITE)
    warm = 1.0 - 0.1  # at switch-on
    # each channel's part above black is max - a_c; the black itself warms up too
    expected = (100.0 - 0.3) * warm + 0.3 * warm + 0.05 + 0.1
    assert float(m.true_xyz()[1]) == pytest.approx(expected, rel=1e-12)
    red = xyz_of(1.0, PRIMARIES_XY[0])
    assert red[1] == 1.0 and red[0] == pytest.approx(0.64 / 0.33)


def test_the_meter_noise_has_the_spread_it_is_given() -> None:
    """2000 readings of a 50 cd/m^2 patch with 1 % proportional noise: their sd within the
    chi-square interval (99.9 %) of 0.5 cd/m^2."""
    m = DisplayModel(noise_rel=0.01, seed=3)
    m.show((0.8, 0.8, 0.8))
    y = np.array([m.measure()[1] for _ in range(2000)])  # type: ignore[index]
    sd = 0.01 * float(m.true_xyz()[1])
    n = len(y) - 1
    lo, hi = (sd * math.sqrt(chi2.ppf(q, n) / n) for q in (0.0005, 0.9995))
    assert lo < float(np.std(y, ddof=1)) < hi


# -- Konica Minolta LS-100 / CS-100A --------------------------------------------------------


def test_an_ls100_on_its_line_measures_the_patch() -> None:
    model = DisplayModel(seed=1)
    with EmulatedMeter(model) as em:
        meter = Minolta(em.port)
        try:
            com = meter._com  # the line as the driver set it: 4800 baud, 7E2
            assert (com.baudrate, com.bytesize, com.parity, com.stopbits) == (4800, 7, "E", 2)
            model.show(WHITE)
            reading = meter.measure()
            # the emulated meter prints 5 significant digits: 5e-5 of the value
            assert reading.luminance_cd_m2 == pytest.approx(float(model.true_xyz()[1]), rel=5e-5)
            model.show((0.5, 0.5, 0.5))
            half = meter.measure().luminance_cd_m2
            assert half == pytest.approx(float(model.true_xyz()[1]), rel=5e-5)
        finally:
            meter.close()
        assert em.commands[:2] == ["MDS,04", "MES"]  # absolute mode first


def test_a_minolta_on_another_line_setting_is_a_clear_error_not_a_hang(monkeypatch) -> None:
    """The emulated meter, like the real one, cannot read 9600 baud: the driver gives up after
    its attempts, saying what to check."""
    monkeypatch.setitem(minolta_mod.LINE, "baudrate", 9600)
    with EmulatedMeter(DisplayModel()) as em:
        started = time.monotonic()
        with pytest.raises(MeterError, match=r"no reply .* switched on with F held"):
            Minolta(em.port, reply_timeout_s=0.3, attempts=2)
        assert time.monotonic() - started < 5.0


def test_range_over_and_a_first_dim_measurement_are_named() -> None:
    model = DisplayModel(range_min_cd_m2=1.0)
    with EmulatedMeter(model) as em:
        meter = Minolta(em.port)
        model.show(WHITE)
        meter.measure()  # bright first
        model.show((0.0, 0.0, 0.0))  # 0.35 cd/m^2: below the range
        with pytest.raises(MeterRangeError, match="range over"):
            meter.measure()
        meter.close()
    sulky = DisplayModel()
    with EmulatedMeter(sulky, sulks_below_cd_m2=5.0) as em:
        meter = Minolta(em.port, reply_timeout_s=0.3)
        sulky.show((0.1, 0.1, 0.1))
        with pytest.raises(MeterError, match="measure a bright patch first"):
            meter.measure()
        sulky.show(WHITE)
        with pytest.raises(MeterError, match="no reply"):  # it stays silent
            meter.measure()
        meter.close()


def test_a_cs100a_adds_the_chromaticity() -> None:
    model = DisplayModel()
    with EmulatedMeter(model, "cs100a") as em:
        meter = Minolta(em.port, model="CS-100A")
        model.show((1.0, 0.0, 0.0))
        reading = meter.measure()
        meter.close()
    assert reading.xyz is not None
    true = model.true_xyz()
    x, y = true[0] / true.sum(), true[1] / true.sum()
    # x and y are printed to 4 decimals (at most 5e-5 off each), Y to 5 significant digits:
    # X = x Y / y and Z = (1 - x - y) Y / y inherit those errors, Z most (1 - x - y is small
    # for a red primary)
    e = 5e-5
    bounds = (e * (1 / x + 1 / y) + e, e, e * (2 / (1 - x - y) + 1 / y) + e)
    for got, want, rel in zip(reading.xyz, true, bounds, strict=True):
        assert abs(got - want) <= rel * abs(want) * 1.01


def test_a_port_that_is_not_there_is_named() -> None:
    with pytest.raises(MeterError, match="cannot open port /dev/quadprobe-no-such-port"):
        Minolta("/dev/quadprobe-no-such-port")


# -- CRS ColorCAL MKII -----------------------------------------------------------------------


def test_fixed_point_matrix_elements_as_the_meter_stores_them() -> None:
    """Minolta fixed point: v * 10000 for v >= 0, -v * 10000 + 50000 for v < 0 (hand: 10630
    is 1.063, 50347 is -0.0347)."""
    assert from_fixed_point(10630) == pytest.approx(1.063)
    assert from_fixed_point(50347) == pytest.approx(-0.0347)
    assert to_fixed_point(-0.0347) == 50347 and to_fixed_point(1.063) == 10630
    with pytest.raises(ValueError):
        from_fixed_point(100_000)


def test_a_colorcal_reads_its_matrix_and_gives_xyz() -> None:
    model = DisplayModel(seed=2)
    with EmulatedMeter(model, "colorcal", serial_number="E99001") as em:
        meter = ColorCal(em.port)
        try:
            assert meter.serial_number == "E99001"
            np.testing.assert_allclose(meter.matrix, em.matrix, atol=1e-12)
            model.show((0.2, 0.7, 0.4))
            reading = meter.measure()
            # raw values to 6 significant digits, through the matrix
            np.testing.assert_allclose(reading.xyz, model.true_xyz(), rtol=2e-5)
            assert reading.luminance_cd_m2 == reading.xyz[1]  # type: ignore[index]
            with pytest.raises(MeterError, match="cover it"):
                meter.calibrate_zero()  # the patch is lit
        finally:
            meter.close()
    dark = DisplayModel(black_cd_m2=0.0, flare_cd_m2=0.0)
    with EmulatedMeter(dark, "colorcal") as em:
        meter = ColorCal(em.port)
        meter.calibrate_zero()  # covered: zeroed
        meter.close()


# -- manual entry ------------------------------------------------------------------------------


def test_manual_entry_asks_again_until_a_luminance_and_q_stops() -> None:
    out = io.StringIO()
    meter = ManualEntry(io.StringIO("twelve\n-1\n12.5\nq\n"), out)
    assert meter.measure().luminance_cd_m2 == 12.5
    assert "'twelve' is not a number" in out.getvalue() and "at least 0" in out.getvalue()
    with pytest.raises(MeterError, match="stopped"):
        meter.measure()


# -- ArgyllCMS spotread ------------------------------------------------------------------------


def _fake_spotread(tmp_path, body: str):
    path = tmp_path / "spotread"
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(0o755)
    return str(path)


def test_spotread_is_run_once_per_reading_and_its_result_line_parsed(tmp_path) -> None:
    """A stand-in for spotread prints what spotread prints in emissive mode (its result line:
    XYZ, then D50 Lab); the arguments it was given are checked."""
    from quadprobe.meters.spotread import Spotread, parse_result

    args = tmp_path / "args"
    exe = _fake_spotread(tmp_path, f'echo "$@" >> {args}\n'
                         'echo "Place instrument on spot to be measured"\n'
                         'echo " Result is XYZ: 26.799524 28.406951 30.317612, D50 Lab: '
                         '60.245047 -1.014627 -3.061203"\n')  # fmt: skip
    meter = Spotread(2, executable=exe)
    reading = meter.measure()
    assert reading.luminance_cd_m2 == 28.406951
    assert reading.xyz == (26.799524, 28.406951, 30.317612)
    assert args.read_text().split() == ["-c", "2", "-e", "-O"]
    assert parse_result("Result is XYZ: 95.047, 100.000, 108.883") == (95.047, 100.0, 108.883)
    assert parse_result("Instrument not found") is None


def test_spotread_failing_or_silent_or_absent_is_named(tmp_path) -> None:
    from quadprobe.meters.spotread import Spotread

    failing = Spotread(executable=_fake_spotread(tmp_path, 'echo "No instrument" >&2\nexit 1\n'))
    with pytest.raises(MeterError, match="exited 1 without a reading: No instrument"):
        failing.measure()
    (tmp_path / "slow").mkdir()
    slow = Spotread(executable=_fake_spotread(tmp_path / "slow", "sleep 5\n"), timeout_s=0.5)
    with pytest.raises(MeterError, match=r"no reading within 0\.5 s"):
        slow.measure()
    with pytest.raises(MeterError, match="apt-get install argyll"):
        Spotread(executable="quadprobe-no-spotread")
